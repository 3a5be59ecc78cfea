//! The stepladder / compass walker as a [`HybridSystem`]: continuous state x, discrete state
//! x_d = contact state per foot (off / stick / slide) plus guard memory, the guards of
//! MODEL.md §4 and the jump maps of §3.

use nalgebra::{Vector2, Vector5};

use super::contact::{
    accelerations, foot_acceleration, foot_velocity, impulse_system, Contact, ContactProblem,
    ContactSolution,
};
use super::decorator::Decorator;
use super::dynamics::{
    hip_jacobian, kinetic_energy, kinetic_energy_of, mass_matrix, points, potential_energy,
    u_prime, DecoratorMount, Ground,
};
use super::params::Params;
use super::trig::Angles;
use crate::hybrid::{same_bits, GuardSet, HybridSystem, Jump};

/// Dimension of the continuous state x.
pub const NX: usize = 13;
/// x[0..4]: q_f = (xA, yA, θ1, θ2); x[4..8]: q̇_f; x[8], x[9]: θ3, θ̇3;
/// x[10]: ∫Q3 θ̇3 dt; x[11]: ∫|Q3 θ̇3| dt; x[12]: friction dissipation ∫Σ μ λ_n |v_t| dt.
pub const IX_QD: usize = 4;
pub const IX_TH3: usize = 8;
pub const IX_TH3D: usize = 9;
pub const IX_W_DRIVE: usize = 10;
pub const IX_W_DRIVE_ABS: usize = 11;
pub const IX_W_FRICTION: usize = 12;

/// Extended coordinates q = (xA, yA, θ1, θ2, θ3) of x.
pub fn q_of(x: &[f64; NX]) -> Vector5<f64> {
    Vector5::new(x[0], x[1], x[2], x[3], x[IX_TH3])
}

/// d/dt (foot B − foot A) = l (θ̇1 u'(θ1) − θ̇2 u'(θ2)): with foot B sticking, foot A moves at
/// minus this. One expression for the flow and the projection, so both give the same bits.
#[inline]
fn leg_offset_rate(l: f64, ang: &Angles, x: &[f64; NX]) -> Vector2<f64> {
    l * (x[6] * ang.u_prime(0) - x[7] * ang.u_prime(1))
}

/// sin and cos of θ1, θ2, θ3 of x.
#[inline]
pub fn angles(x: &[f64; NX]) -> Angles {
    Angles::new(x[2], x[3], x[IX_TH3])
}

/// Extended velocities q̇ of x.
pub fn qd_of(x: &[f64; NX]) -> Vector5<f64> {
    Vector5::new(x[4], x[5], x[6], x[7], x[IX_TH3D])
}

/// Which foot may touch down when (MODEL.md §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gait {
    /// The paper's: A stays behind B; `legs_crossed` is a failure.
    Stepladder,
    /// Alternating legs; a touchdown counts only with the swing foot ahead.
    Compass,
}

/// Ground contact model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactModel {
    /// Coulomb friction: feet stick or slide (default).
    Coulomb,
    /// The paper's simplification: feet on the ground always stick.
    Stick,
}

/// With [`ContactModel::Stick`]: what a friction-cone violation does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrictionPolicy {
    /// Count violations (events `friction_violation`), keep sticking.
    Flag,
    /// End the trajectory with failure `slip`.
    Fail,
}

/// Failures that end a trajectory (MODEL.md §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Failure {
    Fall = 1,
    Flight = 2,
    LegsCrossed = 3,
    Slip = 4,
    Painleve = 5,
    Numerical = 6,
    EventCap = 7,
    /// Not physics: the task's cycle controller (`decision = "cycle"`) did not finish its
    /// cycle within `max_cycle_time` (a lift that never lifts, a settle that never rests).
    Stuck = 8,
}

impl Failure {
    pub const ALL: [Failure; 8] = [
        Failure::Fall,
        Failure::Flight,
        Failure::LegsCrossed,
        Failure::Slip,
        Failure::Painleve,
        Failure::Numerical,
        Failure::EventCap,
        Failure::Stuck,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Failure::Fall => "fall",
            Failure::Flight => "flight",
            Failure::LegsCrossed => "legs_crossed",
            Failure::Slip => "slip",
            Failure::Painleve => "painleve",
            Failure::Numerical => "numerical",
            Failure::EventCap => "event_cap",
            Failure::Stuck => "stuck",
        }
    }
    pub fn from_code(c: u8) -> Option<Self> {
        Self::ALL.iter().copied().find(|f| *f as u8 == c)
    }
}

/// Thresholds of the guards and maps. Units on every field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelOptions {
    pub gait: Gait,
    pub contact: ContactModel,
    pub friction: FrictionPolicy,
    /// Where the decorator's drive reacts (MODEL.md §8; default the hip, the paper's model).
    pub mount: DecoratorMount,
    /// `fall` when the hip height above the ground drops below this fraction of l [–].
    pub fall_height: f64,
    /// A swing foot's touchdown guard arms once it is this high [m].
    pub arm_height: f64,
    /// Before arming, a foot sinking this deep counts as a grazing touchdown [m].
    pub sink_depth: f64,
    /// A foot leaving an impact slower than this is kept down (Zeno rest) [m/s]. MODEL.md says
    /// ~1e-5; measured: at 1e-5 decorator rocking chatters past the 64-event cap within one
    /// control step. 1e-3 m/s rebounds 5e-8 m (v²/2g): nothing visible is lost.
    pub zeno_speed: f64,
    /// Complementarity tolerance on impulses [N s] and velocities [m/s].
    pub tol: f64,
    /// Compass gait: the swing foot must be this far ahead (fraction of l) to touch down [–].
    pub scuff_margin: f64,
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self {
            gait: Gait::Stepladder,
            contact: ContactModel::Coulomb,
            friction: FrictionPolicy::Flag,
            mount: DecoratorMount::Hip,
            fall_height: 0.4,
            arm_height: 1e-6,
            sink_depth: 1e-9,
            zeno_speed: 1e-3,
            tol: 1e-10,
            scuff_margin: 1e-3,
        }
    }
}

/// Discrete state x_d: contact per foot and the guard memory that belongs to the hybrid state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mode {
    pub feet: [Contact; 2],
    /// Touchdown guard armed (the foot has risen above `arm_height` since it left).
    pub armed: [bool; 2],
    /// Where a sticking foot is pinned (world frame).
    pub anchor: [Vector2<f64>; 2],
    /// Stick model, policy `flag`: the foot is currently outside its friction cone.
    pub violating: [bool; 2],
}

impl Mode {
    pub fn new(feet: [Contact; 2]) -> Self {
        Self {
            feet,
            armed: [false; 2],
            anchor: [Vector2::zeros(); 2],
            violating: [false; 2],
        }
    }
    /// "A" (A on the ground only), "B", "DS" (both) or "flight".
    pub fn support_name(&self) -> &'static str {
        match (self.feet[0].on_ground(), self.feet[1].on_ground()) {
            (true, false) => "A",
            (false, true) => "B",
            (true, true) => "DS",
            (false, false) => "flight",
        }
    }
}

/// A foot moving slower than this along the ground is at rest [m/s]: it may stick, and a slide
/// from it is decided by the accelerations (`resolve_contacts`).
const REST_SPEED: f64 = 1e-8;

/// The slip-stop guard fires at s·v_t = −SLIP_REVERSAL_SPEED [m/s], not at 0. A slide may
/// begin with s·v_t slightly negative: from rest (the event state comes from the dense output,
/// not quite on the constraints: ~1e-10 m/s; `resolve_contacts` picks the direction by the
/// accelerations while |v_t| ≤ 1e-9 m/s) or after an impact (s·v_t⁺ ≥ −tol). With the guard
/// at s·v_t such a slide started past its guard, and if the tangential acceleration turned
/// against the slip direction the reversal was no "positive → ≤ 0" crossing and was missed:
/// the foot slid backwards under a friction force pointing the same way (energy in), and the
/// next settle found no consistent state (`painleve`: 103 of 34k random decorator episodes).
/// Above those residuals, below REST_SPEED: at the located reversal the foot may stick.
const SLIP_REVERSAL_SPEED: f64 = 5e-9;

/// Guards s_i of the walker. All falling (event when s goes from > 0 to ≤ 0). The payload is
/// the foot (0 = A, 1 = B) as a byte: a mode's guard set is then 24 bytes, not 136 (`perf`
/// put 3.9 % of a compass control step in copying it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GuardId {
    /// s = h(foot) (armed) or h(foot) + sink_depth (not yet armed).
    Touchdown(u8),
    /// s = λ_n.
    Liftoff(u8),
    /// s = μ λ_n − |λ_t| of a sticking foot (Coulomb model).
    SlipStart(u8),
    /// s = sign · v_t + [`SLIP_REVERSAL_SPEED`] of a sliding foot.
    SlipStop(u8),
    /// Stick model: s = μ λ_n − |λ_t| (entering violation) ...
    FrictionViolation(u8),
    /// ... and s = |λ_t| − μ λ_n (leaving it).
    FrictionRestored(u8),
    /// Stepladder gait: s = s(B) − s(A).
    LegsCrossed,
    /// s = h(hip) − fall_height · l.
    Fall,
}

impl GuardId {
    /// The foot a guard belongs to, if any.
    pub fn foot(self) -> Option<usize> {
        match self {
            GuardId::Touchdown(k)
            | GuardId::Liftoff(k)
            | GuardId::SlipStart(k)
            | GuardId::SlipStop(k)
            | GuardId::FrictionViolation(k)
            | GuardId::FrictionRestored(k) => Some(usize::from(k)),
            GuardId::LegsCrossed | GuardId::Fall => None,
        }
    }

    /// The guard is a function of the contact forces (needs the contact system solved).
    pub fn needs_forces(self) -> bool {
        matches!(
            self,
            GuardId::Liftoff(_)
                | GuardId::SlipStart(_)
                | GuardId::FrictionViolation(_)
                | GuardId::FrictionRestored(_)
        )
    }
}

/// What happened at an event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventKind {
    Touchdown,
    HipImpulse,
    Liftoff,
    SlipStart,
    SlipStop,
    FrictionViolation,
    FrictionRestored,
    Failure(Failure),
}

impl EventKind {
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Touchdown => "touchdown",
            EventKind::HipImpulse => "hip_impulse",
            EventKind::Liftoff => "liftoff",
            EventKind::SlipStart => "slip_start",
            EventKind::SlipStop => "slip_stop",
            EventKind::FrictionViolation => "friction_violation",
            EventKind::FrictionRestored => "friction_restored",
            EventKind::Failure(f) => f.name(),
        }
    }
}

/// Report of one event (MODEL.md §3: kind, time, S, Λ per foot, KE⁻, KE⁺, work of P, drive
/// impulse Λ3 and its work). For continuous events (liftoff, slip) `impulse` holds the contact
/// forces λ at the event and the energies are equal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub kind: EventKind,
    pub t: f64,
    /// The foot the event concerns (0 = A, 1 = B), if any.
    pub foot: Option<usize>,
    pub feet_before: [Contact; 2],
    pub feet_after: [Contact; 2],
    /// (Λ_t, Λ_n) per foot in the slope frame [N s] (or λ [N] for continuous events).
    pub impulse: [Vector2<f64>; 2],
    pub ke_minus: f64,
    pub ke_plus: f64,
    /// P · (v_hip⁻ + v_hip⁺)/2 [J].
    pub work_hip: f64,
    /// Λ3 = D_3f Δq̇_f [N m s].
    pub drive_impulse: f64,
    /// Λ3 θ̇3 [J].
    pub drive_work: f64,
    /// −Σ Λ·(v⁻ + v⁺)/2 over the staying feet: energy the plastic impact dissipates, plus the
    /// energy removed by projecting the post-event state onto the ground (≤ M g sink_depth) [J].
    pub loss: f64,
    /// A foot was kept down (Zeno rest) rather than leave slower than `zeno_speed`.
    pub zeno: bool,
    /// Positions of feet A and B along the slope, s = t·p, at the event [m] (positions do not
    /// jump): where a foot lifts off or touches down, for MODEL.md §9's air advance.
    pub feet_s: [f64; 2],
}

impl Event {
    pub fn continuous(
        kind: EventKind,
        t: f64,
        foot: Option<usize>,
        before: [Contact; 2],
        after: [Contact; 2],
        ke: f64,
    ) -> Self {
        Self {
            kind,
            t,
            foot,
            feet_before: before,
            feet_after: after,
            impulse: [Vector2::zeros(); 2],
            ke_minus: ke,
            ke_plus: ke,
            work_hip: 0.0,
            drive_impulse: 0.0,
            drive_work: 0.0,
            loss: 0.0,
            zeno: false,
            feet_s: [0.0; 2],
        }
    }

    /// The event with the feet's positions of state x.
    pub fn at(mut self, walker: &Walker, x: &[f64; NX]) -> Self {
        self.feet_s = walker.feet_along(x);
        self
    }
}

/// One walker: parameters, options and decorator source. Implements the hybrid system.
#[derive(Clone, Copy, Debug)]
pub struct Walker {
    pub params: Params,
    pub ground: Ground,
    pub opts: ModelOptions,
    pub decorator: Decorator,
}

/// Result of an impulsive event: new state and mode, or a failure.
pub type ImpactResult = Result<([f64; NX], Mode, Event), Box<(Failure, Event)>>;

impl Walker {
    pub fn new(params: Params, opts: ModelOptions) -> Self {
        Self {
            params,
            ground: Ground::new(params.slope),
            opts,
            decorator: Decorator::default(),
        }
    }

    fn force_tol(&self) -> f64 {
        1e-9 * self.params.total_mass() * self.params.g
    }

    fn accel_tol(&self) -> f64 {
        1e-9 * self.params.g
    }

    /// θ̈3 of the decorator source at (t, x). The state-feedback sources (a commanded
    /// acceleration, the tracking drive that holds the 4-DOF walkers' decorator) inline; the
    /// prescribed Fourier motion is evaluated out of line.
    #[inline]
    pub fn theta3_dd(&self, t: f64, x: &[f64; NX]) -> f64 {
        let (th3, th3_d) = (x[IX_TH3], x[IX_TH3D]);
        match self.decorator.feedback_acceleration(th3, th3_d) {
            Some(a) => a,
            None => self.decorator.acceleration(t, th3, th3_d),
        }
    }

    /// The contact system solved at (t, x) for contact states `feet`: (solution, Q3).
    pub fn solve(
        &self,
        feet: [Contact; 2],
        t: f64,
        x: &[f64; NX],
    ) -> Option<(ContactSolution, f64)> {
        self.solve_at(feet, t, x, &angles(x))
    }

    /// [`Walker::solve`] with the state's trigonometry `ang` given.
    fn solve_at(
        &self,
        feet: [Contact; 2],
        t: f64,
        x: &[f64; NX],
        ang: &Angles,
    ) -> Option<(ContactSolution, f64)> {
        let qd = qd_of(x);
        accelerations(
            &self.params,
            &self.ground,
            ang,
            &qd,
            self.theta3_dd(t, x),
            feet,
            self.opts.mount,
        )
    }

    /// Heights of foot A, foot B and the hip above the ground, and s(B) − s(A).
    pub fn heights(&self, x: &[f64; NX]) -> (f64, f64, f64, f64) {
        self.heights_at(x, &angles(x))
    }

    /// [`Walker::heights`] with the state's trigonometry `ang` given.
    pub fn heights_at(&self, x: &[f64; NX], ang: &Angles) -> (f64, f64, f64, f64) {
        let l = self.params.l();
        let foot_a = Vector2::new(x[0], x[1]);
        let hip = foot_a + l * ang.u(0);
        let foot_b = hip - l * ang.u(1);
        let gr = &self.ground;
        (
            gr.height(&foot_a),
            gr.height(&foot_b),
            gr.height(&hip),
            gr.along(&(foot_b - foot_a)),
        )
    }

    /// Positions of feet A and B along the slope, s = t·p [m].
    pub fn feet_along(&self, x: &[f64; NX]) -> [f64; 2] {
        self.feet_along_at(x, &angles(x))
    }

    /// [`Walker::feet_along`] with the trigonometry of x's angles at hand.
    fn feet_along_at(&self, x: &[f64; NX], ang: &Angles) -> [f64; 2] {
        let l = self.params.l();
        let foot_a = Vector2::new(x[0], x[1]);
        let foot_b = foot_a + l * (ang.u(0) - ang.u(1));
        [self.ground.along(&foot_a), self.ground.along(&foot_b)]
    }

    /// The drive's reaction rate θ̇k of state x (0 on the hip mount): the drive's power is
    /// Q3 (θ̇3 − θ̇k) (MODEL.md §8).
    #[inline(always)]
    fn reaction_rate(&self, x: &[f64; NX]) -> f64 {
        self.opts.mount.reaction_rate(&x[IX_QD..IX_QD + 4])
    }

    /// Total kinetic energy (legs, hip, decorator) [J].
    pub fn kinetic(&self, x: &[f64; NX]) -> f64 {
        kinetic_energy(&self.params, &q_of(x), &qd_of(x))
    }

    /// Projection onto the constraints of the mode (no drift): both feet on the ground ⇒
    /// θ2 = 2γ − θ1 (equal legs); a sticking foot at its anchor with zero velocity; a sliding
    /// foot on the ground line with zero normal velocity. Also re-imposes a prescribed θ3(t).
    pub fn project(&self, mode: &Mode, t: f64, x: &mut [f64; NX]) {
        self.project_at(mode, t, x, None);
    }

    /// [`Walker::project`] with the trigonometry of x's angles at hand (`ang`).
    fn project_at(&self, mode: &Mode, t: f64, x: &mut [f64; NX], ang: Option<&Angles>) {
        let l = self.params.l();
        let gamma = self.params.slope;
        let n = self.ground.n;
        let on = [mode.feet[0].on_ground(), mode.feet[1].on_ground()];
        if on[0] && on[1] {
            // φ_i = θ_i − γ: both feet on the ground ⇔ φ2 = −φ1. Split the defect evenly.
            let d = 0.5 * ((x[2] - gamma) + (x[3] - gamma));
            x[2] -= d;
            x[3] -= d;
            let e = 0.5 * (x[6] + x[7]);
            x[6] -= e;
            x[7] -= e;
            // With a foot sticking, the only motion left in DS is the other foot's slip
            // l (θ̇1 u'(θ1) − θ̇2 u'(θ2))·t. Both sticking (the rigid arch of MODEL.md §2) or
            // that slip at rest (≤ REST_SPEED): the mechanism is at rest. Left over, θ̇ ≠ 0
            // pinning one foot hands the other the stopped foot's residual velocity, and a
            // foot that "sticks" or starts a slide with it misses its later transitions.
            if mode.feet.contains(&Contact::Stick) {
                let slip = l * (x[6] * u_prime(x[2]) - x[7] * u_prime(x[3]));
                if mode.feet == [Contact::Stick, Contact::Stick]
                    || self.ground.t.dot(&slip).abs() <= REST_SPEED
                {
                    x[6] = 0.0;
                    x[7] = 0.0;
                }
            }
        }
        // Offset foot B − foot A and its rate, given the angles (not needed on a sticking A).
        // The angles given hold unless the double-support projection above moved them.
        let ang = ang.filter(|_| !(on[0] && on[1]));
        let offset = |x: &[f64; NX]| {
            let ang = ang.copied().unwrap_or_else(|| angles(x));
            (l * (ang.u(0) - ang.u(1)), leg_offset_rate(l, &ang, x))
        };
        let (pa, va) = if mode.feet[0] == Contact::Stick {
            (mode.anchor[0], Vector2::zeros())
        } else if mode.feet[1] == Contact::Stick {
            let (dp, dv) = offset(x);
            (mode.anchor[1] - dp, -dv)
        } else {
            let (dp, dv) = offset(x);
            let mut pa = Vector2::new(x[0], x[1]);
            let mut va = Vector2::new(x[4], x[5]);
            if on[0] {
                pa -= n.dot(&pa) * n;
                va -= n.dot(&va) * n;
            } else if on[1] {
                pa -= n.dot(&(pa + dp)) * n;
                va -= n.dot(&(va + dv)) * n;
            }
            (pa, va)
        };
        x[0] = pa[0];
        x[1] = pa[1];
        x[4] = va[0];
        x[5] = va[1];
        if let Some((th, thd)) = self.decorator.exact(t) {
            x[IX_TH3] = th;
            x[IX_TH3D] = thd;
        }
    }

    /// s_i of guard `id` at x (MODEL.md §4), given the state's trigonometry and, for the force
    /// guards, the contact solution (`None`: the contact system is singular, s = NaN).
    fn guard_at(
        &self,
        mode: &Mode,
        id: GuardId,
        x: &[f64; NX],
        ang: &Angles,
        sol: Option<&ContactSolution>,
    ) -> f64 {
        let mu = self.params.mu;
        let heights = || self.heights_at(x, ang);
        let k = id.foot().unwrap_or(0);
        match id {
            GuardId::Touchdown(_) => {
                let (h_a, h_b, _, _) = heights();
                let h = if k == 0 { h_a } else { h_b };
                if mode.armed[k] {
                    h
                } else {
                    h + self.opts.sink_depth
                }
            }
            GuardId::Liftoff(_) => sol.map_or(f64::NAN, |s| s.lambda[k][1]),
            GuardId::SlipStart(_) | GuardId::FrictionViolation(_) => {
                sol.map_or(f64::NAN, |s| mu * s.lambda[k][1] - s.lambda[k][0].abs())
            }
            GuardId::FrictionRestored(_) => {
                sol.map_or(f64::NAN, |s| s.lambda[k][0].abs() - mu * s.lambda[k][1])
            }
            GuardId::SlipStop(_) => {
                let s = match mode.feet[k] {
                    Contact::Slide(s) => f64::from(s),
                    _ => 1.0,
                };
                let qd = qd_of(x);
                s * foot_velocity(&self.params, &self.ground, ang, &qd, k)[0] + SLIP_REVERSAL_SPEED
            }
            GuardId::LegsCrossed => heights().3,
            GuardId::Fall => heights().2 - self.opts.fall_height * self.params.l(),
        }
    }

    /// Anchors of the sticking feet at their current positions, projected onto the ground.
    fn set_anchors(&self, mode: &mut Mode, x: &[f64; NX]) {
        let pts = points(&self.params, &q_of(x));
        let n = self.ground.n;
        for (k, p) in [pts.foot_a, pts.foot_b].iter().enumerate() {
            if mode.feet[k] == Contact::Stick {
                mode.anchor[k] = p - n.dot(p) * n;
            }
        }
    }

    /// Acceleration-level complementarity (MODEL.md §4): the contact state of the feet on the
    /// ground that is consistent at (t, x). Options per foot are tried in order of preference
    /// (keep the current state first, except for the foot whose guard fired, which tries the
    /// transition first); combinations by total rank. `None`: no consistent state (Painlevé).
    pub fn resolve_contacts(
        &self,
        feet: [Contact; 2],
        t: f64,
        x: &[f64; NX],
        trigger: Option<GuardId>,
    ) -> Option<[Contact; 2]> {
        let q = q_of(x);
        let qd = qd_of(x);
        let ang = Angles::of(&q);
        let (p, gr) = (&self.params, &self.ground);
        let th3dd = self.theta3_dd(t, x);
        // Every candidate's equations share the state's terms: computed once.
        let mut problem = ContactProblem::new(p, gr, &ang, &qd, th3dd, self.opts.mount);
        let current = problem.solve(feet);
        let mut options = [[Contact::Off; 4]; 2];
        let mut counts = [0usize; 2];
        for k in 0..2 {
            // A sticking foot starts to slide against its sticking force.
            let d: i8 = match current {
                Some((sol, _)) if sol.lambda[k][0] > 0.0 => -1,
                _ => 1,
            };
            let (list, n) = match (feet[k], self.opts.contact) {
                (Contact::Off, _) => ([Contact::Off; 4], 1),
                (_, ContactModel::Stick) => (
                    [Contact::Stick, Contact::Off, Contact::Off, Contact::Off],
                    2,
                ),
                (Contact::Stick, ContactModel::Coulomb) => (
                    [
                        Contact::Stick,
                        Contact::Slide(d),
                        Contact::Slide(-d),
                        Contact::Off,
                    ],
                    4,
                ),
                (Contact::Slide(s), ContactModel::Coulomb) => (
                    [
                        Contact::Slide(s),
                        Contact::Stick,
                        Contact::Slide(-s),
                        Contact::Off,
                    ],
                    4,
                ),
            };
            let mut list = list;
            // The foot whose guard fired tries its transition first and its current state
            // (at the boundary of consistency) last.
            let preferred = match trigger {
                Some(g @ GuardId::Liftoff(_)) if g.foot() == Some(k) => Some(Contact::Off),
                Some(g @ GuardId::SlipStart(_)) if g.foot() == Some(k) => list[..n]
                    .iter()
                    .copied()
                    .find(|c| matches!(c, Contact::Slide(_))),
                Some(g @ GuardId::SlipStop(_)) if g.foot() == Some(k) => Some(Contact::Stick),
                _ => None,
            };
            if let Some(c) = preferred {
                let mut reordered = [Contact::Off; 4];
                let mut m = 0;
                reordered[m] = c;
                m += 1;
                for &o in &list[..n] {
                    if o != c && o != feet[k] {
                        reordered[m] = o;
                        m += 1;
                    }
                }
                if feet[k] != c {
                    reordered[m] = feet[k];
                    m += 1;
                }
                debug_assert_eq!(m, n);
                list = reordered;
            }
            options[k] = list;
            counts[k] = n;
        }
        let (ft, at) = (self.force_tol(), self.accel_tol());
        // Stick model: the foot whose λ_n crossed zero leaves (MODEL.md §4). It may not stay
        // stuck at λ_n ≈ 0: its tangential force does not vanish with λ_n (nothing bounds it in
        // this model), so the sticking solution stays consistent at the crossing and would go
        // on pulling on the ground (λ_n −47 … −116 N on a vaulting compass walker, measured).
        // With Coulomb friction |λ_t| ≤ μ λ_n makes λ = 0 there, and leaving is consistent.
        let must_leave = match trigger {
            Some(g @ GuardId::Liftoff(_)) if self.opts.contact == ContactModel::Stick => g.foot(),
            _ => None,
        };
        for rank in 0..(counts[0] + counts[1] - 1) {
            for i in 0..counts[0] {
                if rank < i || rank - i >= counts[1] {
                    continue;
                }
                let cand = [options[0][i], options[1][rank - i]];
                let solved = if cand == feet {
                    current
                } else {
                    problem.solve(cand)
                };
                let Some((sol, _)) = solved else {
                    continue;
                };
                let mut qdd = Vector5::zeros();
                qdd.fixed_rows_mut::<4>(0).copy_from(&sol.qdd_f);
                qdd[4] = th3dd;
                let ok = (0..2).all(|k| {
                    if !feet[k].on_ground() {
                        return true;
                    }
                    let lam = sol.lambda[k];
                    match cand[k] {
                        Contact::Off => foot_acceleration(p, gr, &ang, &qd, &qdd, k)[1] >= -at,
                        Contact::Stick => {
                            // Sticking needs the foot at rest along the ground.
                            let vt = foot_velocity(p, gr, &ang, &qd, k)[0];
                            must_leave != Some(k)
                                && vt.abs() <= REST_SPEED
                                && lam[1] >= -ft
                                && (self.opts.contact == ContactModel::Stick
                                    || lam[0].abs() <= p.mu * lam[1] + ft)
                        }
                        Contact::Slide(s) => {
                            let vt = foot_velocity(p, gr, &ang, &qd, k)[0];
                            let at_t = foot_acceleration(p, gr, &ang, &qd, &qdd, k)[0];
                            // Below REST_SPEED the foot may stick, so the slip direction
                            // is the acceleration's there too (with 1e-9 m/s a foot
                            // drifting at 2.4e-9 m/s could neither stick nor slide the way
                            // it accelerates: a `painleve` on a 6° slope, measured).
                            lam[1] >= -ft
                                && (if vt.abs() > REST_SPEED {
                                    vt * f64::from(s) > 0.0
                                } else {
                                    at_t * f64::from(s) >= -at
                                })
                        }
                    }
                });
                if ok {
                    return Some(cand);
                }
            }
        }
        None
    }

    /// The impulsive map with complementarity (MODEL.md §3): touchdown of `striking` (P = 0)
    /// or a hip impulse P (striking = None). Tries staying sets S largest first.
    pub fn impulsive_event(
        &self,
        mode: &Mode,
        t: f64,
        x: &[f64; NX],
        striking: Option<usize>,
        hip_impulse: Vector2<f64>,
    ) -> ImpactResult {
        let (p, gr) = (&self.params, &self.ground);
        let q = q_of(x);
        let qd_m = qd_of(x);
        let ang = Angles::of(&q);
        let candidate = [
            mode.feet[0].on_ground() || striking == Some(0),
            mode.feet[1].on_ground() || striking == Some(1),
        ];
        // Subsets largest first; among singletons the striking foot first.
        let order: [[bool; 2]; 4] = if striking == Some(1) {
            [[true, true], [false, true], [true, false], [false, false]]
        } else {
            [[true, true], [true, false], [false, true], [false, false]]
        };
        let stays: &[Contact] = match self.opts.contact {
            ContactModel::Coulomb => &[Contact::Stick, Contact::Slide(1), Contact::Slide(-1)],
            ContactModel::Stick => &[Contact::Stick],
        };
        let tol = self.opts.tol.max(1e-12 * p.total_mass());
        let kind = if striking.is_some() {
            EventKind::Touchdown
        } else {
            EventKind::HipImpulse
        };
        // One factored system for every staying set tried below.
        let system = impulse_system(p, gr, &ang, &qd_m, hip_impulse, candidate, self.opts.mount);
        let impulses = system.sets();
        let mut slip_only: Option<[Contact; 2]> = None;
        let mut chosen: Option<([Contact; 2], ContactSolution)> = None;
        let mut chosen_size = 0;
        // MODEL.md §3: the outcome of the largest consistent S must be unique. Every choice of
        // that size is tried; a second consistent one with another q̇⁺ (the reference's
        // tolerance, 1e-9 abs + rel) makes the case ambiguous: a Painlevé failure, not a guess.
        let mut ambiguous = false;
        'sets: for set in order {
            if (set[0] && !candidate[0]) || (set[1] && !candidate[1]) {
                continue;
            }
            let size = usize::from(set[0]) + usize::from(set[1]);
            if chosen.is_some() && size < chosen_size {
                break;
            }
            let opts_k = |k: usize| if set[k] { stays } else { &[Contact::Off][..] };
            for &c0 in opts_k(0) {
                for &c1 in opts_k(1) {
                    let cand = [c0, c1];
                    let Some(sol) = impulses.solve(cand) else {
                        continue;
                    };
                    let mut qd_p = qd_m;
                    for i in 0..4 {
                        qd_p[i] += sol.qdd_f[i];
                    }
                    let mut friction_ok = true;
                    let ok = (0..2).all(|k| {
                        if !candidate[k] {
                            return true;
                        }
                        let lam = sol.lambda[k];
                        let v = foot_velocity(p, gr, &ang, &qd_p, k);
                        match cand[k] {
                            Contact::Off => v[1] >= -tol,
                            Contact::Stick => {
                                if lam[0].abs() > p.mu * lam[1] + tol {
                                    friction_ok = false;
                                }
                                lam[1] >= -tol
                            }
                            Contact::Slide(s) => lam[1] >= -tol && v[0] * f64::from(s) >= -tol,
                        }
                    });
                    if ok && friction_ok {
                        match &chosen {
                            None => {
                                chosen = Some((cand, sol));
                                chosen_size = size;
                            }
                            Some((_, first)) => {
                                let differs = (0..4).any(|i| {
                                    let (a, b) = (qd_m[i] + first.qdd_f[i], qd_p[i]);
                                    (a - b).abs() > 1e-9 + 1e-9 * b.abs()
                                });
                                if differs {
                                    ambiguous = true;
                                    break 'sets;
                                }
                            }
                        }
                        continue;
                    }
                    if ok && slip_only.is_none() {
                        slip_only = Some(cand);
                    }
                }
            }
        }
        let d = mass_matrix(p, &ang);
        let ke_minus = kinetic_energy_of(&d, &qd_m);
        let feet_s = self.feet_along_at(x, &ang);
        // The failure's event, built only when one happens.
        let fail = |f: Failure| {
            let event = Event {
                feet_s,
                ..Event::continuous(
                    EventKind::Failure(f),
                    t,
                    striking,
                    mode.feet,
                    mode.feet,
                    ke_minus,
                )
            };
            Err(Box::new((f, event)))
        };
        if ambiguous {
            return fail(Failure::Painleve);
        }
        let mut violation = false;
        let (mut feet, mut sol) = match (chosen, slip_only, self.opts.contact) {
            (Some(c), _, _) => c,
            (None, Some(cand), ContactModel::Stick)
                if self.opts.friction == FrictionPolicy::Flag =>
            {
                violation = true;
                (cand, impulses.solve(cand).expect("solved above"))
            }
            // Stick model, no sticking set at all (sticking would need the ground to pull):
            // frictionless, a consistent set always exists (the Delassus matrix is positive
            // definite), so it is the sticking rows that fail: the foot would have to slide
            // (MODEL.md §3), not a Painlevé case.
            (None, _, ContactModel::Stick) => return fail(Failure::Slip),
            _ => return fail(Failure::Painleve),
        };
        // Zeno rest: a foot that was on the ground, or is striking it, and would leave slower
        // than zeno_speed is kept down (MODEL.md §4). The striking foot counts too: rebounding
        // at ~0 speed it would re-strike at once, an event storm instead of a rest.
        let mut zeno = false;
        {
            let mut qd_p = qd_m;
            for i in 0..4 {
                qd_p[i] += sol.qdd_f[i];
            }
            let mut forced = feet;
            for k in 0..2 {
                if feet[k] == Contact::Off && candidate[k] {
                    let vn = foot_velocity(p, gr, &ang, &qd_p, k)[1];
                    if vn < self.opts.zeno_speed {
                        forced[k] = Contact::Stick;
                        zeno = true;
                    }
                }
            }
            if zeno {
                // The rest is the limit of the impacts it replaces. Keeping a foot down that
                // would leave at v_n < zeno_speed takes, by construction, a pull of O(m v_n):
                // the plastic map already rejected the set with that foot staying because its
                // Λ_n < 0 (with Λ_n ≥ 0 required here no Zeno rest was ever accepted: 256 of
                // 256 random decorator episodes ended in `event_cap`, measured). Over the
                // accumulating impacts that O(v_n) pull is balanced by the O(v_n) impulse of
                // the continuous forces (the sequence lasts O(v_n / g)), so a rest is
                // consistent when (1) the pull is of that order, at most stopping the whole
                // mass at zeno_speed (M v_z) — before, any Λ_n < 0 passed, e.g. −0.21 N s to
                // glue down a foot that left at 0.9 mm/s normal but skidded at 6.7 cm/s — and
                // (2) after it the contact force pushes every foot kept down (λ_n ≥ 0), inside
                // its cone or sliding: the acceleration-level settle below releases the foot
                // otherwise. A rest that needs more than that leaves the foot to leave.
                let pull = p.total_mass() * self.opts.zeno_speed;
                let mut best = None;
                'z: for &c0 in if forced[0] == Contact::Stick && feet[0] == Contact::Off {
                    stays
                } else {
                    std::slice::from_ref(&feet[0])
                } {
                    for &c1 in if forced[1] == Contact::Stick && feet[1] == Contact::Off {
                        stays
                    } else {
                        std::slice::from_ref(&feet[1])
                    } {
                        let cand = [c0, c1];
                        if let Some(s) = impulses.solve(cand) {
                            let cone = (0..2).all(|k| match cand[k] {
                                Contact::Stick => {
                                    s.lambda[k][1] >= -pull
                                        && (s.lambda[k][0].abs()
                                            <= p.mu * (s.lambda[k][1] + pull) + tol
                                            || self.opts.contact == ContactModel::Stick)
                                }
                                Contact::Slide(sg) => {
                                    if s.lambda[k][1] < -pull {
                                        return false;
                                    }
                                    let mut qd_p = qd_m;
                                    for i in 0..4 {
                                        qd_p[i] += s.qdd_f[i];
                                    }
                                    foot_velocity(p, gr, &ang, &qd_p, k)[0] * f64::from(sg) >= -tol
                                }
                                Contact::Off => true,
                            });
                            if cone {
                                best = Some((cand, s));
                                break 'z;
                            }
                        }
                    }
                }
                match best {
                    Some((c, s)) => {
                        feet = c;
                        sol = s;
                    }
                    None => zeno = false,
                }
            }
        }
        if !feet[0].on_ground() && !feet[1].on_ground() {
            return fail(Failure::Flight);
        }
        let mut qd_p = qd_m;
        for i in 0..4 {
            qd_p[i] += sol.qdd_f[i];
        }
        let drive_impulse: f64 = (0..4).map(|i| d[(4, i)] * sol.qdd_f[i]).sum();
        // The drive's work at the impact: Λ3 (θ̇3 − (θ̇k⁻ + θ̇k⁺)/2), θ̇k = 0 on the hip.
        let reaction_rate = match self.opts.mount.leg() {
            None => 0.0,
            Some(k) => 0.5 * (qd_m[2 + k] + qd_p[2 + k]),
        };
        let j_hip = hip_jacobian(p, &ang);
        let v_hip_mean = 0.5 * (j_hip * qd_m + j_hip * qd_p);
        let mut loss = 0.0;
        for k in 0..2 {
            if feet[k].on_ground() {
                let vm = foot_velocity(p, gr, &ang, &qd_m, k);
                let vp = foot_velocity(p, gr, &ang, &qd_p, k);
                loss -= sol.lambda[k].dot(&(0.5 * (vm + vp)));
            }
        }
        let mut x_new = *x;
        for i in 0..4 {
            x_new[IX_QD + i] = qd_p[i];
        }
        let mut new_mode = Mode { feet, ..*mode };
        for k in 0..2 {
            if !feet[k].on_ground() {
                new_mode.armed[k] = false;
            }
            new_mode.violating[k] = false;
        }
        self.set_anchors(&mut new_mode, &x_new);
        // Until the projection x_new has x's angles: its energies from D and q at hand.
        let v_minus = potential_energy(p, &q);
        let unprojected = kinetic_energy_of(&d, &qd_of(&x_new)) + v_minus;
        self.project_at(&new_mode, t, &mut x_new, Some(&ang));
        // A grazing touchdown is located at h = −sink_depth (MODEL.md §4), so putting the feet
        // back on the ground lifts the mechanism by up to that depth. The energy of that
        // projection (≤ M g sink_depth, 3e-8 J on the stepladder) is booked with the event's
        // loss: unbooked, it broke the ledger identity by that much per grazing touchdown.
        let q_plus = q_of(&x_new);
        let (ke_plus, v_plus) = if same_bits(&q_plus.into(), &q.into()) {
            (kinetic_energy_of(&d, &qd_of(&x_new)), v_minus)
        } else {
            (self.kinetic(&x_new), potential_energy(p, &q_plus))
        };
        loss += unprojected - (ke_plus + v_plus);
        // The feet that stay have zero normal velocity: acceleration-level complementarity.
        let Some(settled) = self.resolve_contacts(new_mode.feet, t, &x_new, None) else {
            return fail(Failure::Painleve);
        };
        if settled != new_mode.feet {
            new_mode.feet = settled;
            for k in 0..2 {
                if !settled[k].on_ground() {
                    new_mode.armed[k] = false;
                }
            }
            self.set_anchors(&mut new_mode, &x_new);
        }
        if !settled[0].on_ground() && !settled[1].on_ground() {
            return fail(Failure::Flight);
        }
        let event = Event {
            kind: if violation {
                EventKind::FrictionViolation
            } else {
                kind
            },
            t,
            foot: striking,
            feet_before: mode.feet,
            feet_after: new_mode.feet,
            impulse: sol.lambda,
            ke_minus,
            ke_plus,
            work_hip: hip_impulse.dot(&v_hip_mean),
            drive_impulse,
            drive_work: drive_impulse * (x[IX_TH3D] - reaction_rate),
            loss,
            zeno,
            feet_s,
        };
        Ok((x_new, new_mode, event))
    }

    /// A continuous contact transition (liftoff, slip start/stop) decided by
    /// acceleration-level complementarity.
    fn contact_transition(
        &self,
        mode: &Mode,
        guard: GuardId,
        t: f64,
        x: &[f64; NX],
    ) -> Jump<NX, Mode, Event> {
        let kind = match guard {
            GuardId::Liftoff(_) => EventKind::Liftoff,
            GuardId::SlipStart(_) => EventKind::SlipStart,
            GuardId::SlipStop(_) => EventKind::SlipStop,
            _ => unreachable!("not a contact transition"),
        };
        let foot = guard.foot().expect("a foot's guard");
        let ke = self.kinetic(x);
        let mut event =
            Event::continuous(kind, t, Some(foot), mode.feet, mode.feet, ke).at(self, x);
        if let Some((sol, _)) = self.solve(mode.feet, t, x) {
            event.impulse = sol.lambda;
        }
        let Some(feet) = self.resolve_contacts(mode.feet, t, x, Some(guard)) else {
            // Stick model: a foot at λ_n = 0 that cannot leave (it would accelerate into the
            // ground) needed a tangential force without a normal one: it would have to slide.
            let failure = match (guard, self.opts.contact) {
                (GuardId::Liftoff(_), ContactModel::Stick) => Failure::Slip,
                _ => Failure::Painleve,
            };
            event.kind = EventKind::Failure(failure);
            return Jump::Stop {
                x: *x,
                mode: *mode,
                record: event,
                reason: failure as u8,
            };
        };
        let mut new_mode = Mode { feet, ..*mode };
        for k in 0..2 {
            if !feet[k].on_ground() && mode.feet[k].on_ground() {
                new_mode.armed[k] = false;
            }
        }
        self.set_anchors(&mut new_mode, x);
        event.feet_after = feet;
        if !feet[0].on_ground() && !feet[1].on_ground() {
            event.kind = EventKind::Failure(Failure::Flight);
            return Jump::Stop {
                x: *x,
                mode: new_mode,
                record: event,
                reason: Failure::Flight as u8,
            };
        }
        let mut x_new = *x;
        self.project(&new_mode, t, &mut x_new);
        // Pinning a foot that stopped at s·v_t = −SLIP_REVERSAL_SPEED shifts the mechanism's
        // velocity by that much: ~1e-8 J on the stepladder, booked like an impact's.
        let ke_plus = self.kinetic(&x_new);
        let v = |x: &[f64; NX]| potential_energy(&self.params, &q_of(x));
        event.loss = (ke + v(x)) - (ke_plus + v(&x_new));
        event.ke_plus = ke_plus;
        Jump::Continue {
            x: x_new,
            mode: new_mode,
            record: event,
        }
    }
}

impl HybridSystem<NX> for Walker {
    type Mode = Mode;
    type Guard = GuardId;
    type Record = Event;
    /// The contact solution and the state's trigonometry.
    type Aux = (ContactSolution, Angles);

    fn flow_aux(
        &self,
        mode: &Mode,
        t: f64,
        x: &[f64; NX],
        dx: &mut [f64; NX],
        aux: Option<&mut (ContactSolution, Angles)>,
    ) -> bool {
        let th3dd = self.theta3_dd(t, x);
        let ang = angles(x);
        let qd = qd_of(x);
        let Some((sol, q3)) = accelerations(
            &self.params,
            &self.ground,
            &ang,
            &qd,
            th3dd,
            mode.feet,
            self.opts.mount,
        ) else {
            return false;
        };
        for i in 0..4 {
            dx[i] = x[IX_QD + i];
            dx[IX_QD + i] = sol.qdd_f[i];
        }
        // In single support on a sticking foot, foot A's velocity is fixed by the constraint
        // (zero, or minus the legs' offset rate when B sticks): the flow reads that instead of
        // x[4..6], so the projection after a step, which sets x[0..2] and x[4..6] to exactly
        // these values, leaves the flow unchanged (`after_step` reports it; the next step
        // reuses its first stage and the guards their forces).
        match mode.feet {
            [Contact::Stick, Contact::Off] => {
                dx[0] = 0.0;
                dx[1] = 0.0;
            }
            [Contact::Off, Contact::Stick] => {
                let v_a = -leg_offset_rate(self.params.l(), &ang, x);
                dx[0] = v_a[0];
                dx[1] = v_a[1];
            }
            _ => {}
        }
        dx[IX_TH3] = x[IX_TH3D];
        dx[IX_TH3D] = th3dd;
        let power = match self.opts.mount {
            DecoratorMount::Hip => q3 * x[IX_TH3D],
            _ => q3 * (x[IX_TH3D] - self.reaction_rate(x)),
        };
        dx[IX_W_DRIVE] = power;
        // ∫|Q3 w3| dt is the total variation of x[IX_W_DRIVE] (`variation`), not integrated.
        dx[IX_W_DRIVE_ABS] = 0.0;
        let mut friction = 0.0;
        for k in 0..2 {
            if let Contact::Slide(_) = mode.feet[k] {
                let vt = foot_velocity(&self.params, &self.ground, &ang, &qd, k)[0];
                friction -= sol.lambda[k][0] * vt;
            }
        }
        dx[IX_W_FRICTION] = friction;
        if let Some(a) = aux {
            *a = (sol, ang);
        }
        true
    }

    /// The state's tail is θ3, θ̇3, then the ledger W_drive, |W_drive|, W_friction: without a
    /// sliding foot the friction work does not change; with the decorator still (at rest and
    /// commanded to stay) neither do θ3, θ̇3 nor the drive work (Q3 θ̇3 = 0). The compass walker
    /// integrates 8 of 13 components. Both feet sticking with the frame and the decorator at
    /// rest is a rest point (0): the rigid arch of MODEL.md §2 has q̈_f = 0, the projection
    /// left q̇_f exactly 0 there, and no guard then changes (the forces are those of statics).
    /// A leg mount's drive works on a still decorator too (Q3 θ̇k), so its work is integrated.
    fn active_len(&self, mode: &Mode, _t: f64, x: &[f64; NX]) -> usize {
        if mode.feet.iter().any(|c| matches!(c, Contact::Slide(_))) {
            NX
        } else if x[IX_TH3D] == 0.0 && self.decorator.is_still(x[IX_TH3]) {
            let rest = matches!(mode.feet, [Contact::Stick, Contact::Stick])
                && x[IX_QD..IX_QD + 4].iter().all(|v| *v == 0.0);
            if rest {
                0
            } else if self.opts.mount == DecoratorMount::Hip {
                IX_TH3
            } else {
                IX_W_FRICTION
            }
        } else {
            IX_W_FRICTION
        }
    }

    /// The gross drive work ∫|Q3 w3| dt = the total variation of the signed drive work.
    fn variation(&self) -> Option<(usize, usize)> {
        Some((IX_W_DRIVE, IX_W_DRIVE_ABS))
    }

    /// The ledger (W_drive, |W_drive|, W_friction) in units of M g l, the energy of lifting
    /// the whole walker by a leg length: atol 1e-9 then asks the same relative accuracy of the
    /// energies as of the angles (rad) and the positions (m, against l). In joules (atol 1e-9
    /// J, 4e-12 of M g l for the stepladder) the drive work set the step of the leg-B
    /// decorator task in 73 % of its DOPRI5 steps, while nothing reads it back.
    fn quadratures(&self) -> Option<(usize, f64)> {
        let p = &self.params;
        Some((IX_W_DRIVE, p.total_mass() * p.g * p.l()))
    }

    fn guards(&self, mode: &Mode) -> GuardSet<GuardId> {
        let mut g = GuardSet::default();
        for k in 0..2u8 {
            match mode.feet[usize::from(k)] {
                Contact::Off => g.push(GuardId::Touchdown(k)),
                Contact::Stick => {
                    g.push(GuardId::Liftoff(k));
                    match (self.opts.contact, mode.violating[usize::from(k)]) {
                        (ContactModel::Coulomb, _) => g.push(GuardId::SlipStart(k)),
                        (ContactModel::Stick, false) => g.push(GuardId::FrictionViolation(k)),
                        (ContactModel::Stick, true) => g.push(GuardId::FrictionRestored(k)),
                    }
                }
                Contact::Slide(_) => {
                    g.push(GuardId::Liftoff(k));
                    g.push(GuardId::SlipStop(k));
                }
            }
        }
        if self.opts.gait == Gait::Stepladder {
            g.push(GuardId::LegsCrossed);
        }
        g.push(GuardId::Fall);
        g
    }

    fn guard_values(
        &self,
        mode: &Mode,
        guards: &GuardSet<GuardId>,
        t: f64,
        x: &[f64; NX],
        aux: Option<&(ContactSolution, Angles)>,
        out: &mut [f64],
    ) {
        if let Some((sol, ang)) = aux {
            for i in 0..guards.len() {
                out[i] = self.guard_at(mode, guards.get(i), x, ang, Some(sol));
            }
            return;
        }
        let needs_forces = (0..guards.len()).any(|i| guards.get(i).needs_forces());
        let ang = angles(x);
        let sol = if needs_forces {
            self.solve_at(mode.feet, t, x, &ang).map(|s| s.0)
        } else {
            None
        };
        for i in 0..guards.len() {
            out[i] = self.guard_at(mode, guards.get(i), x, &ang, sol.as_ref());
        }
    }

    fn guard_value(&self, mode: &Mode, guard: GuardId, t: f64, x: &[f64; NX]) -> f64 {
        let ang = angles(x);
        let sol = if guard.needs_forces() {
            self.solve_at(mode.feet, t, x, &ang).map(|s| s.0)
        } else {
            None
        };
        self.guard_at(mode, guard, x, &ang, sol.as_ref())
    }

    fn jump(&self, mode: &Mode, guard: GuardId, t: f64, x: &[f64; NX]) -> Jump<NX, Mode, Event> {
        let ke = self.kinetic(x);
        let stop = |f: Failure| Jump::Stop {
            x: *x,
            mode: *mode,
            record: Event::continuous(EventKind::Failure(f), t, None, mode.feet, mode.feet, ke)
                .at(self, x),
            reason: f as u8,
        };
        match guard {
            GuardId::Touchdown(k) => {
                let k = usize::from(k);
                // Stepladder gait: a swing foot landing on the other foot (θ1 = θ2, s_B = s_A:
                // the touchdown and legs_crossed guards vanish together) has crossed the legs;
                // mapped into double support instead, the coincident feet broke the arch's
                // projection (0.43 rad moved, energy created, then `numerical`).
                if self.opts.gait == Gait::Stepladder {
                    let (_, _, _, ds) = self.heights(x);
                    if ds <= 1e-9 * self.params.l() {
                        return stop(Failure::LegsCrossed);
                    }
                }
                if self.opts.gait == Gait::Compass {
                    let (_, _, _, ds) = self.heights(x);
                    let ahead = if k == 1 { ds } else { -ds };
                    if ahead <= self.opts.scuff_margin * self.params.l() {
                        return Jump::Ignore;
                    }
                }
                match self.impulsive_event(mode, t, x, Some(k), Vector2::zeros()) {
                    Ok((x, mode, record)) => Jump::Continue { x, mode, record },
                    Err(b) => Jump::Stop {
                        x: *x,
                        mode: *mode,
                        record: b.1,
                        reason: b.0 as u8,
                    },
                }
            }
            GuardId::Liftoff(_) | GuardId::SlipStart(_) | GuardId::SlipStop(_) => {
                self.contact_transition(mode, guard, t, x)
            }
            GuardId::FrictionViolation(_) if self.opts.friction == FrictionPolicy::Fail => {
                stop(Failure::Slip)
            }
            // Stick model, policy `flag`: count the cone's crossings, keep sticking.
            GuardId::FrictionViolation(k) | GuardId::FrictionRestored(k) => {
                let k = usize::from(k);
                let entering = matches!(guard, GuardId::FrictionViolation(_));
                let mut m = *mode;
                m.violating[k] = entering;
                let kind = if entering {
                    EventKind::FrictionViolation
                } else {
                    EventKind::FrictionRestored
                };
                let record =
                    Event::continuous(kind, t, Some(k), mode.feet, mode.feet, ke).at(self, x);
                Jump::Continue {
                    x: *x,
                    mode: m,
                    record,
                }
            }
            GuardId::LegsCrossed => stop(Failure::LegsCrossed),
            GuardId::Fall => stop(Failure::Fall),
        }
    }

    fn after_step(
        &self,
        mode: &mut Mode,
        t: f64,
        x: &mut [f64; NX],
        aux: Option<&(ContactSolution, Angles)>,
    ) -> bool {
        let before = *x;
        self.project_at(mode, t, x, aux.map(|a| &a.1));
        // The single-support flows do not read x[0..2], x[4..6] (see `flow_aux`).
        let single_stick = matches!(
            mode.feet,
            [Contact::Stick, Contact::Off] | [Contact::Off, Contact::Stick]
        );
        let flow_kept = single_stick
            && [2, 3, IX_QD + 2, IX_QD + 3]
                .into_iter()
                .chain(IX_TH3..NX)
                .all(|i| x[i] == before[i]);
        // Arm the touchdown guard of a foot that is off and has risen above arm_height (the
        // heights are needed only while some foot waits to be armed).
        if (0..2).any(|k| mode.feet[k] == Contact::Off && !mode.armed[k]) {
            let same_angles = [2, 3, IX_TH3]
                .iter()
                .all(|&i| x[i].to_bits() == before[i].to_bits());
            let (h_a, h_b, _, _) = match aux {
                Some((_, ang)) if same_angles => self.heights_at(x, ang),
                _ => self.heights(x),
            };
            for (k, h) in [h_a, h_b].into_iter().enumerate() {
                if mode.feet[k] == Contact::Off && h > self.opts.arm_height {
                    mode.armed[k] = true;
                }
            }
        }
        flow_kept
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `after_step`'s claim: in single support on a sticking foot the projection moves only
    /// coordinates the flow does not read, so f(project(x)) = f(x) bit for bit (the integrator
    /// then reuses its last stage, the guards their forces).
    #[test]
    fn single_support_projection_keeps_the_flow() {
        let mut rng = crate::rng::Rng::new(11);
        let mut r = || rng.symmetric();
        for preset in ["goswami", "stepladder"] {
            let mut p = Params::preset(preset).unwrap();
            p.slope = 0.03;
            let w = Walker::new(p, ModelOptions::default());
            for feet in [
                [Contact::Stick, Contact::Off],
                [Contact::Off, Contact::Stick],
            ] {
                for _ in 0..50 {
                    let mut mode = Mode::new(feet);
                    mode.armed = [true; 2];
                    let mut x = [0.0; NX];
                    for v in x.iter_mut().take(10) {
                        *v = r();
                    }
                    w.set_anchors(&mut mode, &x);
                    // Drift of foot A's position and velocity away from the constraint.
                    let mut drifted = x;
                    for i in [0, 1, IX_QD, IX_QD + 1] {
                        drifted[i] += 1e-9 * r();
                    }
                    let mut projected = drifted;
                    let kept = w.after_step(&mut mode, 0.3, &mut projected, None);
                    assert!(kept, "{feet:?}");
                    assert_ne!(projected, drifted);
                    let (mut f0, mut f1) = ([0.0; NX], [0.0; NX]);
                    assert!(w.flow(&mode, 0.3, &drifted, &mut f0));
                    assert!(w.flow(&mode, 0.3, &projected, &mut f1));
                    assert_eq!(f0, f1, "{preset} {feet:?}");
                    // And the flow's foot A velocity is the projected one.
                    assert_eq!([f1[0], f1[1]], [projected[IX_QD], projected[IX_QD + 1]]);
                }
            }
            // A mode where it does not hold says so.
            let mut mode = Mode::new([Contact::Stick, Contact::Stick]);
            let mut x = [0.0; NX];
            x[2] = 0.3;
            x[3] = -0.25;
            x[6] = 0.1;
            assert!(!w.after_step(&mut mode, 0.0, &mut x, None));
        }
    }
}
