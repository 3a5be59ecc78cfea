//! The simulation loop of the hybrid state model: integrate f_k, locate the first guard
//! crossing on the step's interpolant, apply Φ_i, continue until the requested time.

use super::integrator::{Dense, Integrator, StepError};
use super::root::find_crossing;
use super::{same_bits, GuardSet, HybridSystem, Jump, MAX_GUARDS};

/// Hybrid state ζ = (x, x_d) with its time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HybridState<const N: usize, M: Copy> {
    pub t: f64,
    pub x: [f64; N],
    pub mode: M,
}

/// Why [`advance`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// Reached the requested time.
    Reached,
    /// `on_event` asked to stop after a jump (e.g. decide at each touchdown).
    Requested,
    /// A jump map ended the trajectory with this model-defined reason.
    Terminal(u8),
    /// More than `max_events` events in one call (an event storm, e.g. Zeno chattering).
    EventCap,
    /// The integrator failed (non-finite flow, singular contact system, step size underflow).
    Numerical(StepError),
}

/// Settings of the loop.
#[derive(Clone, Copy, Debug)]
pub struct LoopSettings {
    /// Event time tolerance [s] of the root finder.
    pub t_tol: f64,
    /// Events allowed per call before [`Stop::EventCap`].
    pub max_events: usize,
}

impl Default for LoopSettings {
    fn default() -> Self {
        Self {
            t_tol: 1e-11,
            max_events: 64,
        }
    }
}

/// The guard set and values at the state where an [`advance`] reached its end time, for the
/// next call to start from: without it each call begins by evaluating every guard, a contact
/// solve for the force guards (one flow's worth of work per control step). The caller keeps it
/// only while neither that state nor the system changes (else [`GuardMemo::forget`]).
/// With them, the flow's by-products at that state when the loop had them (the walker's
/// trigonometry: the task's observation reads it instead of recomputing it).
#[derive(Clone, Copy, Debug)]
pub struct GuardMemo<G: Copy, A: Copy> {
    guards: GuardSet<G>,
    values: [f64; MAX_GUARDS],
    aux: Option<A>,
    valid: bool,
}

impl<G: Copy, A: Copy> Default for GuardMemo<G, A> {
    fn default() -> Self {
        Self {
            guards: GuardSet::default(),
            values: [0.0; MAX_GUARDS],
            aux: None,
            valid: false,
        }
    }
}

impl<G: Copy, A: Copy> GuardMemo<G, A> {
    pub fn forget(&mut self) {
        self.valid = false;
    }
    pub fn is_valid(&self) -> bool {
        self.valid
    }
    /// The flow's by-products at the state the memo was left at (valid memo only).
    pub fn aux(&self) -> Option<&A> {
        self.aux.as_ref().filter(|_| self.valid)
    }
}

/// Advances ζ to `t_end` through any number of events. Every jump's record goes to
/// `on_event`, which returns `true` to stop right after that jump ([`Stop::Requested`]).
pub fn advance<const N: usize, S: HybridSystem<N>>(
    sys: &S,
    z: &mut HybridState<N, S::Mode>,
    t_end: f64,
    integ: &mut Integrator,
    settings: &LoopSettings,
    memo: &mut GuardMemo<S::Guard, S::Aux>,
    mut on_event: impl FnMut(S::Record) -> bool,
) -> Stop {
    let mut events = 0usize;
    integ.quadratures = sys.quadratures().unwrap_or((usize::MAX, 1.0));
    let mut g0 = [0.0; MAX_GUARDS];
    let mut g1 = [0.0; MAX_GUARDS];
    let mut dense = Dense::default();
    let mut last_aux = S::Aux::default();
    let mut guards;
    // The flow's by-products at the current (t, x), when known.
    let mut end_aux = None;
    if memo.valid {
        guards = memo.guards;
        g0 = memo.values;
    } else {
        guards = sys.guards(&z.mode);
        sys.guard_values(&z.mode, &guards, z.t, &z.x, None, &mut g0[..guards.len()]);
    }
    memo.valid = false;
    while z.t < t_end {
        let mode = z.mode;
        // The by-products of the step's end-of-step evaluation and its time: it is the step's
        // last and at its end (t1, x1) (DOPRI5's FSAL stage, RK4's Hermite slope; the contract
        // of `Integrator::step`), where the guards are evaluated next. Debug builds check x too.
        let mut last_t = f64::NAN;
        #[cfg(debug_assertions)]
        let mut last_x = [0.0; N];
        let active = sys.active_len(&mode, z.t, &z.x);
        if active == 0 {
            // A rest point (see `HybridSystem::active_len`): x and the guard values g0 hold
            // until t_end; integrating ẋ = 0 would return the same x bit for bit (and the
            // controller's step sizes are replayed).
            #[cfg(debug_assertions)]
            {
                let mut dx = [f64::NAN; N];
                assert!(
                    !sys.flow(&mode, z.t, &z.x, &mut dx) || dx.iter().all(|v| *v == 0.0),
                    "a rest point that moves"
                );
            }
            integ.skip_rest(z.t, t_end);
            z.t = t_end;
            end_aux = None; // not evaluated at t_end (the same values, unless t enters them)
            break;
        }
        let mut flow = |t: f64, x: &[f64; N], dx: &mut [f64; N], at_end: bool| {
            let ok = sys.flow_aux(&mode, t, x, dx, at_end.then_some(&mut last_aux));
            if at_end {
                last_t = if ok { t } else { f64::NAN };
            }
            #[cfg(debug_assertions)]
            {
                if at_end {
                    last_x = *x;
                }
                assert!(
                    !ok || dx[active..].iter().all(|v| *v == 0.0),
                    "a component past active_len moved"
                );
            }
            ok
        };
        let (t1, mut x1) = match integ.step(&mut flow, z.t, &z.x, t_end, &mut dense, active) {
            Ok(s) => s,
            Err(e) => return Stop::Numerical(e),
        };
        let n = guards.len();
        let aux = (last_t == t1).then_some(&last_aux);
        #[cfg(debug_assertions)]
        assert!(
            aux.is_none() || last_x == x1,
            "last stage not at the step's end"
        );
        sys.guard_values(&z.mode, &guards, t1, &x1, aux, &mut g1[..n]);
        if g1[..n].iter().any(|v| v.is_nan()) {
            return Stop::Numerical(StepError::FlowFailed);
        }
        // A DOP853 step's interpolant is computed only when read: for a guard that changed
        // sign (or dipped, below), or a variation whose integrand may have.
        let mut plain =
            |t: f64, x: &[f64; N], dx: &mut [f64; N], _: bool| sys.flow(&mode, t, x, dx);
        let variation = sys.variation().filter(|(src, _)| *src < active);
        if !dense.is_complete()
            && ((0..n).any(|i| g0[i] > 0.0 && g1[i] <= 0.0)
                || variation.is_some_and(|(src, _)| !dense.monotone_by_stages(src)))
        {
            if let Err(e) = integ.complete_dense(&mut plain, &mut dense) {
                return Stop::Numerical(e);
            }
        }
        // A guard positive at both ends can dip below 0 inside a long step. DOP853's are long
        // (8 ms on the decorator task, where a swing foot can re-touch and leave within 3 ms,
        // and a sliding foot's normal force go negative for as long): its guards are checked at
        // the step's midpoint too, on the cubic Hermite of the step's ends, then where one dips
        // there, on the interpolant. `dip`: the midpoint and the guards' values there (> 0
        // where none dips); the crossing of a dipping guard is searched up to the midpoint.
        let mut dip: Option<(f64, [f64; MAX_GUARDS])> = None;
        if integ.long_steps() && (0..n).any(|i| g0[i] > 0.0 && g1[i] > 0.0) {
            let t_mid = z.t + 0.5 * (t1 - z.t);
            let mut g_mid = [0.0; MAX_GUARDS];
            let x_mid = dense.eval_cubic(t_mid);
            sys.guard_values(&z.mode, &guards, t_mid, &x_mid, None, &mut g_mid[..n]);
            let dips =
                |i: usize, g_mid: &[f64; MAX_GUARDS]| g0[i] > 0.0 && g1[i] > 0.0 && g_mid[i] <= 0.0;
            if (0..n).any(|i| dips(i, &g_mid)) {
                if let Err(e) = integ.complete_dense(&mut plain, &mut dense) {
                    return Stop::Numerical(e);
                }
                let mut on_interpolant = [1.0; MAX_GUARDS];
                for i in (0..n).filter(|&i| dips(i, &g_mid)) {
                    on_interpolant[i] =
                        sys.guard_value(&z.mode, guards.get(i), t_mid, &dense.eval(t_mid));
                }
                dip = Some((t_mid, on_interpolant));
            }
        }
        // The total-variation quadrature (`HybridSystem::variation`) of a moving component:
        // over a step whose stages keep one sign, |Δx_src|; else from the interpolant.
        // (The start's two entries only: copying the whole start state cost the tasks without
        // a variation 1 % of their instructions.)
        let start = variation.map(|(src, dst)| (z.t, z.x[src], z.x[dst]));
        let add_variation = |t: f64, x: &mut [f64; N]| {
            if let (Some((src, dst)), Some((t0, x0_src, x0_dst))) = (variation, start) {
                x[dst] = x0_dst
                    + if dense.is_complete() {
                        dense.variation(src, t0, x0_src, t, x[src])
                    } else {
                        (x[src] - x0_src).abs()
                    };
            }
        };
        if variation.is_some() {
            add_variation(t1, &mut x1);
            // x[dst] is read by neither the flow nor the guards: the last stage still holds.
            integ.rebase(t1, &x1);
        }
        // Earliest crossing s_i: (+) → (≤ 0) on [t_lo, t1]. A rejected crossing (Jump::Ignore)
        // restarts the search just after it, so one step may hold several candidates.
        let mut t_lo = z.t;
        let mut lo_vals = g0;
        let mut hit = None;
        'search: loop {
            let mut best: Option<(f64, usize)> = None;
            for i in 0..n {
                let (t_end, g_end) = match dip {
                    Some((t_mid, g_mid)) if g_mid[i] <= 0.0 && t_lo < t_mid => (t_mid, g_mid[i]),
                    _ => (t1, g1[i]),
                };
                if lo_vals[i] > 0.0 && g_end <= 0.0 {
                    let id = guards.get(i);
                    let mut s = |t: f64| sys.guard_value(&z.mode, id, t, &dense.eval(t));
                    let tc = find_crossing(&mut s, t_lo, lo_vals[i], t_end, g_end, settings.t_tol);
                    if best.is_none_or(|(tb, _)| tc < tb) {
                        best = Some((tc, i));
                    }
                }
            }
            let Some((tc, i)) = best else { break 'search };
            let xc = if tc >= t1 {
                x1
            } else {
                let mut xc = dense.eval(tc);
                add_variation(tc, &mut xc);
                xc
            };
            match sys.jump(&z.mode, guards.get(i), tc, &xc) {
                Jump::Ignore => {
                    t_lo = tc;
                    sys.guard_values(&z.mode, &guards, tc, &xc, None, &mut lo_vals[..n]);
                    // The ignored guard is past its crossing: it must rise before it counts.
                    lo_vals[i] = lo_vals[i].min(0.0);
                }
                other => {
                    hit = Some((tc, other));
                    break 'search;
                }
            }
        }
        match hit {
            None => {
                z.t = t1;
                z.x = x1;
                let mode_before = z.mode;
                let flow_kept = sys.after_step(&mut z.mode, z.t, &mut z.x, aux);
                let unchanged = same_bits(&z.x, &x1);
                if unchanged && mode_before == z.mode {
                    // Nothing projected or re-armed: the end values start the next step.
                    g0 = g1;
                } else {
                    let aux = if flow_kept {
                        integ.rebase(z.t, &z.x);
                        aux
                    } else {
                        None
                    };
                    sys.guard_values(&z.mode, &guards, z.t, &z.x, aux, &mut g0[..n]);
                }
                // The step's by-products describe the state now if nothing moved, or if
                // the flow there is the same (`after_step`'s report).
                end_aux = if (unchanged && mode_before == z.mode) || flow_kept {
                    aux.copied()
                } else {
                    None
                };
            }
            Some((tc, Jump::Continue { x, mode, record })) => {
                let requested = on_event(record);
                z.t = tc;
                z.x = x;
                z.mode = mode;
                events += 1;
                if events > settings.max_events {
                    return Stop::EventCap;
                }
                if requested {
                    integ.after_jump();
                    return Stop::Requested;
                }
                integ.after_jump();
                end_aux = None;
                guards = sys.guards(&z.mode);
                sys.guard_values(&z.mode, &guards, z.t, &z.x, None, &mut g0[..guards.len()]);
            }
            Some((
                tc,
                Jump::Stop {
                    x,
                    mode,
                    record,
                    reason,
                },
            )) => {
                let _ = on_event(record);
                z.t = tc;
                z.x = x;
                z.mode = mode;
                return Stop::Terminal(reason);
            }
            Some((_, Jump::Ignore)) => unreachable!("ignored crossings are consumed by the search"),
        }
    }
    *memo = GuardMemo {
        guards,
        values: g0,
        aux: end_aux,
        valid: true,
    };
    Stop::Reached
}
