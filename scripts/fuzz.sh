#!/usr/bin/env bash
# Fuzzes luc's readers of user files with AFL++ (docs/fuzzing.md).
#
#   scripts/fuzz.sh TARGET [SECONDS]     one target (default 600 s)
#   scripts/fuzz.sh --all [SECONDS]      every target in turn
#   scripts/fuzz.sh --brief              the default-feature targets for 20 s each, from a debug
#                                        build (what CI runs; the safetensors corpus is replayed
#                                        by the test command's libtorch run instead)
#
# Targets: fixture, drn, lp_certificate, hdf5 (default features) and safetensors (needs libtorch,
# the `deep` feature). Seeds come from fuzz/corpus/TARGET/, findings go to fuzz/out/TARGET/.
# Exit 0 when the run found no crash and no hang, 1 when it did (the files are listed), 2 on a
# usage error. cargo-afl and AFL++ come from `scripts/native.sh afl`.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT="$PWD"
export XDG_DATA_HOME="$ROOT/.native/afl/data"
export PATH="$ROOT/.native/afl/bin:$PATH"
# A container has no CPU governor to set, no core-dump helper to disable and no core to pin.
export AFL_SKIP_CPUFREQ=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1 AFL_NO_AFFINITY=1
export AFL_NO_UI=1 AFL_QUIET=1
TARGETS=(fixture drn lp_certificate hdf5 safetensors)

usage() { echo "usage: scripts/fuzz.sh TARGET|--all|--brief [SECONDS]  (targets: ${TARGETS[*]})" >&2; exit 2; }
[ $# -ge 1 ] || usage
case "$1" in
  --all) want=("${TARGETS[@]}"); secs="${2:-600}" ;;
  --brief) want=(fixture drn lp_certificate hdf5); secs=20; profile=debug ;;
  *) [[ " ${TARGETS[*]} " == *" $1 "* ]] || usage; want=("$1"); secs="${2:-600}" ;;
esac
[[ "$secs" =~ ^[0-9]+$ ]] || usage
# Long runs fuzz an optimised build; the brief smoke run of CI builds in a fraction of the time.
profile="${profile:-release}"
release=(--release)
[ "$profile" = debug ] && release=()
command -v cargo-afl >/dev/null || { echo "error: cargo-afl not found: run scripts/native.sh afl" >&2; exit 2; }

# The fuzz crate has its own Cargo.toml; luc's .cargo/config.toml (LIBTORCH) still applies. The
# libtorch build of the safetensors target has a target folder of its own, so that the default
# targets stay built without libtorch.
bin_of() {
  if [ "$1" = safetensors ]; then echo "fuzz/target/deep/$profile/$1"; else echo "fuzz/target/$profile/$1"; fi
}
if [[ " ${want[*]} " != " safetensors " ]]; then
  (cd fuzz && cargo afl build "${release[@]}" --quiet)
fi
if [[ " ${want[*]} " == *" safetensors "* ]]; then
  (cd fuzz && cargo afl build "${release[@]}" --quiet --features deep --target-dir target/deep --bin safetensors)
fi

found=0
for t in "${want[@]}"; do
  out="fuzz/out/$t"
  rm -rf "$out" && mkdir -p fuzz/out
  # -t: an input that runs past 5 s is a hang; -V: the run's length; the allocation bound is the
  # targets' own allocator (fuzz/src/bound.rs), so AFL's address-space limit is off.
  echo "fuzz: $t for ${secs} s" >&2
  # luc's build script gives its own binaries an rpath to libtorch, not those of the fuzz crate.
  [ "$t" = safetensors ] && export LD_LIBRARY_PATH="$(readlink -f .native/libtorch)/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  cargo afl fuzz -i "fuzz/corpus/$t" -o "$out" -t 5000 -m none -V "$secs" \
    -- "$(bin_of "$t")" > "$out.log" 2>&1 || { cat "$out.log" >&2; exit 1; }
  stats="$out/default/fuzzer_stats"
  execs=$(awk -F' : ' '/^execs_done/ {print $2}' "$stats")
  paths=$(awk -F' : ' '/^corpus_count/ {print $2}' "$stats")
  crashes=$(find "$out/default/crashes" -type f ! -name README.txt | wc -l)
  hangs=$(find "$out/default/hangs" -type f | wc -l)
  echo "fuzz: $t: $execs executions, $paths corpus entries, $crashes crashes, $hangs hangs" >&2
  if [ "$crashes" -gt 0 ] || [ "$hangs" -gt 0 ]; then
    find "$out/default/crashes" "$out/default/hangs" -type f ! -name README.txt >&2
    found=1
  fi
done
exit $found
