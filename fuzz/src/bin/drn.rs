//! AFL target: [`luc_fuzz::targets::drn`] under the allocation bound.

#[global_allocator]
static ALLOC: luc_fuzz::bound::Bounded = luc_fuzz::bound::Bounded;

fn main() {
    afl::fuzz!(|data: &[u8]| luc_fuzz::targets::drn(data));
}
