//! Definition 2 (reliable policy): π is reliable if `∀ s ∈ D ∩ G_f(π)`: every
//! `s_t ∈ supp P(s_t | s₀ = s, π)` (`t ≥ 0`) lies in `G_f(π)`.

use crate::r#gen::{self as g, Shape};
use luc::certificate::replay_exit;
use luc::mdp::dataset_states;
use luc::num::{Rational, Tri};
use luc::theory::region::reliable_region;
use luc::theory::reliable::check_reliable;
use proptest::prelude::*;
use std::collections::BTreeSet;

/// Checks that `exit` is a trajectory of the instance: it starts in `D ∩ G`, follows
/// `supp π(·|s_t)` and `supp P(·|s_t,a_t)`, and ends outside `G`.
fn valid_exit(
    inst: &luc::mdp::Instance<Rational>,
    states: &[usize],
    actions: &[usize],
) -> Result<(), String> {
    let (g, d) = (g::naive_in_g(inst), g::naive_in_d(inst));
    let (Some(&first), Some(&last)) = (states.first(), states.last()) else {
        return Err("empty exit trajectory".into());
    };
    if !(d[first] && g[first]) {
        return Err(format!("exit starts at s{first}, not in D ∩ G"));
    }
    if g[last] {
        return Err(format!("exit ends at s{last}, inside G"));
    }
    if actions.len() + 1 != states.len() {
        return Err("exit has the wrong number of actions".into());
    }
    for (w, &a) in states.windows(2).zip(actions) {
        if !g::moves(inst, w[0]).contains(&(a, w[1])) {
            return Err(format!(
                "exit step s{} -a{}-> s{} is not in supp π × supp P",
                w[0], a, w[1]
            ));
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(g::config("properties/regressions/reliable.txt", 512))]

    /// Def. 2 against brute force: enumerate ALL trajectories with at most `|S| − 1` transitions
    /// (`|S|` states) from every `s ∈ D ∩ G`, following `supp π` and `supp P`. π is reliable iff no
    /// enumerated state is outside `G`; the reachable sets (overall and per start) are the
    /// enumerated states; on failure the `exit` trajectory is valid and as short as the shortest
    /// enumerated trajectory that ends outside `G`.
    #[test]
    fn def2_agrees_with_trajectory_enumeration(case in g::mixed(Shape::small())) {
        let inst = &case.0;
        let n = inst.mdp.n_states;
        let (g, d) = (g::naive_in_g(inst), g::naive_in_d(inst));
        let starts: Vec<usize> = (0..n).filter(|&s| d[s] && g[s]).collect();
        let mut reach_all = BTreeSet::new();
        let mut per_start = Vec::new();
        let mut shortest: Option<usize> = None;
        for &s in &starts {
            let mut reach = BTreeSet::new();
            g::for_each_trajectory(inst, s, n - 1, &mut |states, actions| {
                let last = *states.last().unwrap();
                reach.insert(last);
                if !g[last] {
                    shortest = Some(shortest.map_or(actions.len(), |k: usize| k.min(actions.len())));
                }
            });
            reach_all.extend(reach.iter().copied());
            per_start.push((s, reach.into_iter().collect::<Vec<_>>()));
        }
        let reliable = reach_all.iter().all(|&s| g[s]);

        let d_list = dataset_states(n, &inst.dataset, inst.dataset_states);
        prop_assert_eq!(&d_list, &g::mask_to_list(&d));
        let region = reliable_region(inst.zeta_pi(), g::threshold(inst), 1e-9);
        let v = check_reliable(&inst.mdp, &inst.policy, &region, &d_list, usize::MAX);
        prop_assert_eq!(v.holds, Tri::from_bool(reliable));
        prop_assert_eq!(&v.starts, &starts);
        prop_assert_eq!(&v.reachable, &reach_all.iter().copied().collect::<Vec<_>>());
        prop_assert_eq!(v.per_start.as_ref(), Some(&per_start));
        prop_assert!(v.undecided_exit.is_none());
        match &v.exit {
            None => prop_assert!(reliable, "no exit reported, but a trajectory leaves G"),
            Some(t) => {
                prop_assert!(!reliable);
                if let Err(e) = valid_exit(inst, &t.states, &t.actions) {
                    return Err(TestCaseError::fail(e));
                }
                prop_assert!(replay_exit(inst, &region, &d_list, t));
                prop_assert_eq!(Some(t.actions.len()), shortest, "the exit is not a shortest one");
                let zp = g::naive_zeta_pi(inst);
                prop_assert_eq!(&t.zeta_pi, &t.states.iter().map(|&s| zp[s].clone()).collect::<Vec<_>>());
            }
        }
    }

    /// Def. 2 against layered reachability (`R ← R ∪ succ(R)`, `|S|` rounds) on instances up to
    /// 10 states: same verdict, same reachable set, and the exit's length is the first round at
    /// which `R` contains a state outside `G`.
    #[test]
    fn def2_agrees_with_layered_reachability(case in g::mixed(Shape::general())) {
        let inst = &case.0;
        let n = inst.mdp.n_states;
        let (g, d) = (g::naive_in_g(inst), g::naive_in_d(inst));
        let starts: Vec<usize> = (0..n).filter(|&s| d[s] && g[s]).collect();
        let dist = g::layered_reach(inst, &starts);
        let reach: Vec<usize> = (0..n).filter(|&s| dist[s].is_some()).collect();
        let first_exit = (0..n).filter(|&s| !g[s]).filter_map(|s| dist[s]).min();

        let d_list = g::mask_to_list(&d);
        let region = reliable_region(inst.zeta_pi(), g::threshold(inst), 1e-9);
        let v = check_reliable(&inst.mdp, &inst.policy, &region, &d_list, 0);
        prop_assert_eq!(v.holds, Tri::from_bool(first_exit.is_none()));
        prop_assert_eq!(&v.reachable, &reach);
        prop_assert_eq!(v.exit.as_ref().map(|t| t.actions.len()), first_exit);
        if let Some(t) = &v.exit
            && let Err(e) = valid_exit(inst, &t.states, &t.actions)
        {
            return Err(TestCaseError::fail(e));
        }
        // per_start is listed only while |D ∩ G|·|S| ≤ per_start_limit.
        prop_assert_eq!(v.per_start.is_some(), starts.is_empty());
    }

    /// Def. 2 in `f64`: the three-valued verdict never contradicts the exact one, and when every
    /// state's membership in `G` is decided it equals the exact one (reachable set included).
    #[test]
    fn f64_def2_agrees_with_exact_when_decided(case in g::mixed(Shape::general())) {
        let inst = &case.0;
        let fi = g::to_f64(inst);
        let n = inst.mdp.n_states;
        let d = dataset_states(n, &inst.dataset, inst.dataset_states);
        let ge = reliable_region(inst.zeta_pi(), g::threshold(inst), 1e-9);
        let gf = reliable_region(fi.zeta_pi(), fi.threshold.unwrap(), 1e-9);
        let ve = check_reliable(&inst.mdp, &inst.policy, &ge, &d, usize::MAX);
        let vf = check_reliable(&fi.mdp, &fi.policy, &gf, &d, usize::MAX);
        prop_assert_ne!(vf.holds, ve.holds.not(), "f64 contradicts exact");
        if gf.undecided.is_empty() {
            prop_assert_eq!(vf.holds, ve.holds);
            prop_assert_eq!(&vf.reachable, &ve.reachable);
            prop_assert_eq!(vf.exit.map(|t| t.states.len()), ve.exit.map(|t| t.states.len()));
        }
        if vf.holds == Tri::Unknown {
            prop_assert!(vf.undecided_exit.is_some());
        }
    }
}
