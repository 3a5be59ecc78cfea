//! The generic hybrid state model of the paper (after Sobotka 2007):
//! hybrid state ζ = (x, x_d), per-mode flows ẋ = f_k(t, x), guards s_i(t, x) with a declared
//! crossing direction, and jump maps Φ_i applied when a guard is crossed.
//!
//! This module knows nothing about legs: [`crate::model::walker`] is one implementation of
//! [`HybridSystem`]. [`simulate::advance`] integrates a flow, locates guard crossings by root
//! finding on the step's dense-output interpolant, applies the jump and continues.

pub mod dense;
pub mod dop853;
pub mod integrator;
pub mod root;
pub mod simulate;

/// Whether two states are the same bit for bit (what reusing a flow evaluation or a guard
/// value at a state needs; `==` on floats would also equate 0.0 with −0.0). One xor-or pass
/// that vectorizes: the element-wise float comparisons it replaced were 4 % of a compass
/// control step (cachegrind).
#[inline(always)]
pub fn same_bits<const N: usize>(a: &[f64; N], b: &[f64; N]) -> bool {
    a.iter()
        .zip(b)
        .fold(0u64, |acc, (p, q)| acc | (p.to_bits() ^ q.to_bits()))
        == 0
}

/// Most guards any mode may declare (fixed capacity: no allocation in the hot loop).
pub const MAX_GUARDS: usize = 8;

/// The guards s_i active in one mode: identities only, their values come from
/// [`HybridSystem::guard_values`] in the same order.
#[derive(Clone, Copy, Debug)]
pub struct GuardSet<G: Copy> {
    ids: [Option<G>; MAX_GUARDS],
    len: usize,
}

impl<G: Copy> Default for GuardSet<G> {
    fn default() -> Self {
        Self {
            ids: [None; MAX_GUARDS],
            len: 0,
        }
    }
}

impl<G: Copy> GuardSet<G> {
    pub fn push(&mut self, id: G) {
        assert!(self.len < MAX_GUARDS, "GuardSet capacity exceeded");
        self.ids[self.len] = Some(id);
        self.len += 1;
    }
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn get(&self, i: usize) -> G {
        self.ids[i].expect("guard index in range")
    }
}

/// What a jump map Φ_i produced.
pub enum Jump<const N: usize, M, R> {
    /// Continue in mode `mode` from state `x` (on the safe side of every guard).
    Continue { x: [f64; N], mode: M, record: R },
    /// The located crossing is not an event after all (e.g. a compass-gait swing foot scuffing
    /// the ground behind the stance foot): keep integrating.
    Ignore,
    /// The hybrid trajectory ends here (a failure of the model, e.g. `fall`).
    Stop {
        x: [f64; N],
        mode: M,
        record: R,
        reason: u8,
    },
}

/// A hybrid system in the paper's notation. Every guard is *falling*: an event happens when
/// s_i goes from strictly positive to ≤ 0 (a rising guard is written as −s_i).
pub trait HybridSystem<const N: usize> {
    /// The discrete state x_d (contact modes and any discrete memory such as guard arming).
    type Mode: Copy + PartialEq;
    /// Identity of a guard s_i.
    type Guard: Copy;
    /// What a jump reports (kind, time, impulses, ...).
    type Record;

    /// By-products of a flow evaluation that the guards may reuse at the same (t, x) (the
    /// walker's contact forces: its liftoff and slip guards are those forces).
    type Aux: Copy + Default;

    /// f_k: writes ẋ = f(t, x) for mode `mode`. Returns `false` when the flow is undefined
    /// (singular contact system, non-finite values).
    fn flow(&self, mode: &Self::Mode, t: f64, x: &[f64; N], dx: &mut [f64; N]) -> bool {
        self.flow_aux(mode, t, x, dx, None)
    }

    /// [`HybridSystem::flow`], writing its by-products into `aux` when asked (valid only when
    /// it returns `true`; the loop asks at a step's last stage only). In place: returned by
    /// value they were copied twice per evaluation (112 bytes for the walker).
    fn flow_aux(
        &self,
        mode: &Self::Mode,
        t: f64,
        x: &[f64; N],
        dx: &mut [f64; N],
        aux: Option<&mut Self::Aux>,
    ) -> bool;

    /// Components x[i], i ≥ the returned index, have derivative exactly 0 in `mode` over a
    /// whole step from (t, x) (unused coordinates of this mode: they stay put, and the
    /// integrator need not carry them; the result is bit for bit the same). Default: none.
    /// 0 declares (t, x) a rest point of the mode: ẋ = 0 from there on, so x stays put until
    /// the requested time, and so do the guard values (they may depend on t only through x
    /// there). The loop then skips the integration to the end of the call.
    fn active_len(&self, _mode: &Self::Mode, _t: f64, _x: &[f64; N]) -> usize {
        N
    }

    /// A total-variation quadrature (src, dst): x[dst] accumulates ∫|ẋ_src| dt, the total
    /// variation of x[src], which the loop takes from each step's interpolant (its extrema
    /// between the ends, see [`dense::Dense::variation`]); the flow writes ẋ_dst = 0, and
    /// nothing else may read x[dst] (it does not enter the flow or the guards). Integrated as
    /// ∫|ẋ_src| instead, its integrand kinks wherever ẋ_src changes sign: the error test then
    /// rejects steps around every kink and still leaves a kink-sized quadrature error.
    /// Default: none.
    fn variation(&self) -> Option<(usize, usize)> {
        None
    }

    /// Quadratures (from, unit): the components x[i], i ≥ from, are integrals of the flow that
    /// feed no flow or guard (the walker's energy ledger), in a unit of their own: the error
    /// test takes their absolute tolerance as atol · unit, where the other components' is
    /// atol in their (SI) units. Default: none.
    fn quadratures(&self) -> Option<(usize, f64)> {
        None
    }

    /// The guards active in `mode`.
    fn guards(&self, mode: &Self::Mode) -> GuardSet<Self::Guard>;

    /// Values s_i(t, x) of every guard of `guards` (= `guards(mode)`), in order, into `out`.
    /// `aux`: the by-products of the flow evaluated at this very (t, x), if at hand.
    fn guard_values(
        &self,
        mode: &Self::Mode,
        guards: &GuardSet<Self::Guard>,
        t: f64,
        x: &[f64; N],
        aux: Option<&Self::Aux>,
        out: &mut [f64],
    );

    /// The value of one guard (root finding needs only the one that changed sign). Equal, bit
    /// for bit, to its entry of [`HybridSystem::guard_values`].
    fn guard_value(&self, mode: &Self::Mode, guard: Self::Guard, t: f64, x: &[f64; N]) -> f64;

    /// Φ_i: the jump at a located crossing of `guard` at (t, x).
    fn jump(
        &self,
        mode: &Self::Mode,
        guard: Self::Guard,
        t: f64,
        x: &[f64; N],
    ) -> Jump<N, Self::Mode, Self::Record>;

    /// Called after each accepted integration step: projection back onto the constraints of
    /// the mode (no drift) and updates of the discrete memory (guard arming). Returns `true`
    /// when the flow at the new x is, bit for bit, the flow at the old one (the projection
    /// moved only coordinates this mode's flow does not read): the integrator's last stage and
    /// the guards' by-products then stay valid. `aux`: the flow's by-products at the step's
    /// end (t, x) as it was before the call, when at hand.
    fn after_step(
        &self,
        mode: &mut Self::Mode,
        t: f64,
        x: &mut [f64; N],
        aux: Option<&Self::Aux>,
    ) -> bool;
}
