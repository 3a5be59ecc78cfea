//! Shared tools of the integration tests.
//!
//! * The mechanism of MODEL.md §1 written out again, body by body: positions, velocities and
//!   accelerations of the centres of mass, kinetic and potential energy, linear and angular
//!   momentum. Nothing here uses the simulator's D(q), h or G, so the invariants checked with
//!   it are independent of the derivation in `model::dynamics`.
//! * [`Tap`]: the walker as a hybrid system that records the state just before and just after
//!   every jump, driven by the generic loop `hybrid::simulate::advance` (the `Event` record of
//!   the simulator carries impulses and energies, not states).

// Each test binary uses its own part of this module.
#![allow(dead_code)]

use std::cell::RefCell;

use nalgebra::{Vector2, Vector5};
use stepladder_env::hybrid::integrator::{Integrator, Method};
use stepladder_env::hybrid::simulate::{advance, GuardMemo, HybridState, LoopSettings, Stop};
use stepladder_env::hybrid::{GuardSet, HybridSystem, Jump};
use stepladder_env::model::contact::{Contact, ContactSolution};
use stepladder_env::model::decorator::Decorator;
use stepladder_env::model::params::Params;
use stepladder_env::model::trig::Angles;
use stepladder_env::model::walker::{
    Event, Failure, Gait, GuardId, Mode, ModelOptions, Walker, IX_QD, IX_TH3, IX_TH3D, NX,
};
use stepladder_env::sim::WalkerSim;

/// `StepladderDecorator-v1`'s task (the decorator's drive on leg B) integrated by `method`.
pub fn legb_decorator_task(method: Method) -> stepladder_env::task::TaskConfig {
    use stepladder_env::model::dynamics::DecoratorMount;
    use stepladder_env::task::{Actuation, TaskConfig};
    TaskConfig {
        params: Params::stepladder(),
        actuation: Actuation::Decorator,
        method,
        model: ModelOptions {
            mount: DecoratorMount::LegB,
            ..ModelOptions::default()
        },
        ..TaskConfig::default()
    }
}

/// DOPRI5 at tolerances far below what the tests check.
pub const TIGHT: Method = Method::Dopri5 {
    rtol: 1e-12,
    atol: 1e-13,
    h_max: 0.01,
};

/// u(θ) = (sin θ, cos θ): angle θ clockwise from the upward vertical (MODEL.md §1).
pub fn dir(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.sin(), theta.cos())
}

/// du/dθ.
pub fn dir_rate(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.cos(), -theta.sin())
}

/// 2-D cross product (counter-clockwise positive).
pub fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Slope tangent t = (cos γ, −sin γ) and normal n = (sin γ, cos γ).
pub fn slope_frame(p: &Params) -> (Vector2<f64>, Vector2<f64>) {
    let g = p.slope;
    (
        Vector2::new(g.cos(), -g.sin()),
        Vector2::new(g.sin(), g.cos()),
    )
}

/// A ground force or impulse (λ_t, λ_n) in the slope frame, in world coordinates.
pub fn to_world(p: &Params, lam: &Vector2<f64>) -> Vector2<f64> {
    let (t, n) = slope_frame(p);
    lam[0] * t + lam[1] * n
}

/// A point of the mechanism: position, velocity, acceleration.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    pub r: Vector2<f64>,
    pub v: Vector2<f64>,
    pub a: Vector2<f64>,
}

impl Point {
    /// This point plus `len` · u(θ) with θ(t) having rate `w` and acceleration `wd`.
    fn along(&self, len: f64, theta: f64, w: f64, wd: f64) -> Point {
        Point {
            r: self.r + len * dir(theta),
            v: self.v + len * w * dir_rate(theta),
            a: self.a + len * wd * dir_rate(theta) - len * w * w * dir(theta),
        }
    }
}

/// A rigid body: mass, inertia about its COM, its COM, and its clockwise angular rate.
#[derive(Clone, Copy, Debug)]
pub struct Body {
    pub m: f64,
    pub i: f64,
    pub com: Point,
    pub w: f64,
}

/// The mechanism's points: feet, hip and the four bodies (leg A, leg B, hip mass, decorator).
#[derive(Clone, Copy, Debug)]
pub struct Mechanism {
    pub foot: [Point; 2],
    pub hip: Point,
    pub bodies: [Body; 4],
}

/// MODEL.md §1 for extended coordinates q, rates q̇ and accelerations q̈.
pub fn mechanism(p: &Params, q: &Vector5<f64>, qd: &Vector5<f64>, qdd: &Vector5<f64>) -> Mechanism {
    let l = p.a + p.b;
    let foot_a = Point {
        r: Vector2::new(q[0], q[1]),
        v: Vector2::new(qd[0], qd[1]),
        a: Vector2::new(qdd[0], qdd[1]),
    };
    let hip = foot_a.along(l, q[2], qd[2], qdd[2]);
    let foot_b = hip.along(-l, q[3], qd[3], qdd[3]);
    let com_a = foot_a.along(p.a, q[2], qd[2], qdd[2]);
    let com_b = hip.along(-p.b, q[3], qd[3], qdd[3]);
    let com_t = hip.along(p.l_torso, q[4], qd[4], qdd[4]);
    Mechanism {
        foot: [foot_a, foot_b],
        hip,
        bodies: [
            Body {
                m: p.m_leg,
                i: p.i_leg,
                com: com_a,
                w: qd[2],
            },
            Body {
                m: p.m_leg,
                i: p.i_leg,
                com: com_b,
                w: qd[3],
            },
            Body {
                m: p.m_hip,
                i: 0.0,
                com: hip,
                w: 0.0,
            },
            Body {
                m: p.m_torso,
                i: p.i_torso,
                com: com_t,
                w: qd[4],
            },
        ],
    }
}

fn at_rest(p: &Params, q: &Vector5<f64>, qd: &Vector5<f64>) -> Mechanism {
    mechanism(p, q, qd, &Vector5::zeros())
}

/// Σ ½ m v² + ½ I ω² [J].
pub fn kinetic(p: &Params, q: &Vector5<f64>, qd: &Vector5<f64>) -> f64 {
    at_rest(p, q, qd)
        .bodies
        .iter()
        .map(|b| 0.5 * b.m * b.com.v.norm_squared() + 0.5 * b.i * b.w * b.w)
        .sum()
}

/// Σ m g y [J].
pub fn potential(p: &Params, q: &Vector5<f64>) -> f64 {
    at_rest(p, q, &Vector5::zeros())
        .bodies
        .iter()
        .map(|b| b.m * p.g * b.com.r[1])
        .sum()
}

/// Mechanical energy E = T + V [J].
pub fn energy(p: &Params, q: &Vector5<f64>, qd: &Vector5<f64>) -> f64 {
    kinetic(p, q, qd) + potential(p, q)
}

/// E of a simulator state.
pub fn energy_of(p: &Params, x: &[f64; NX]) -> f64 {
    energy(p, &q_x(x), &qd_x(x))
}

/// Σ m v [kg m/s].
pub fn momentum(p: &Params, q: &Vector5<f64>, qd: &Vector5<f64>) -> Vector2<f64> {
    at_rest(p, q, qd).bodies.iter().map(|b| b.m * b.com.v).sum()
}

/// Angular momentum about the fixed point `o`, counter-clockwise positive [kg m²/s]:
/// Σ m (r − o) × v − I θ̇ (θ is clockwise).
pub fn angular_momentum(p: &Params, q: &Vector5<f64>, qd: &Vector5<f64>, o: &Vector2<f64>) -> f64 {
    at_rest(p, q, qd)
        .bodies
        .iter()
        .map(|b| b.m * cross(&(b.com.r - o), &b.com.v) - b.i * b.w)
        .sum()
}

/// Angular momentum of one body about the point `o` (ccw positive).
pub fn body_angular_momentum(b: &Body, o: &Vector2<f64>) -> f64 {
    b.m * cross(&(b.com.r - o), &b.com.v) - b.i * b.w
}

/// Total mass times the COM acceleration, Σ m a [N].
pub fn mass_times_com_acceleration(
    p: &Params,
    q: &Vector5<f64>,
    qd: &Vector5<f64>,
    qdd: &Vector5<f64>,
) -> Vector2<f64> {
    mechanism(p, q, qd, qdd)
        .bodies
        .iter()
        .map(|b| b.m * b.com.a)
        .sum()
}

/// Centre of mass [m].
pub fn com(p: &Params, q: &Vector5<f64>) -> Vector2<f64> {
    let m = at_rest(p, q, &Vector5::zeros());
    let total: f64 = m.bodies.iter().map(|b| b.m).sum();
    m.bodies.iter().map(|b| b.m * b.com.r).sum::<Vector2<f64>>() / total
}

/// Foot k's velocity (v_t, v_n) in the slope frame.
pub fn foot_velocity(p: &Params, q: &Vector5<f64>, qd: &Vector5<f64>, k: usize) -> Vector2<f64> {
    let (t, n) = slope_frame(p);
    let v = at_rest(p, q, qd).foot[k].v;
    Vector2::new(t.dot(&v), n.dot(&v))
}

/// Foot k's height above the ground.
pub fn foot_height(p: &Params, q: &Vector5<f64>, k: usize) -> f64 {
    let (_, n) = slope_frame(p);
    n.dot(&at_rest(p, q, &Vector5::zeros()).foot[k].r)
}

/// Extended q of a simulator state.
pub fn q_x(x: &[f64; NX]) -> Vector5<f64> {
    Vector5::new(x[0], x[1], x[2], x[3], x[IX_TH3])
}

/// Extended q̇ of a simulator state.
pub fn qd_x(x: &[f64; NX]) -> Vector5<f64> {
    Vector5::new(
        x[IX_QD],
        x[IX_QD + 1],
        x[IX_QD + 2],
        x[IX_QD + 3],
        x[IX_TH3D],
    )
}

/// θ3(t) = A (3/4 − cos ωt + cos 2ωt / 4) [rad]: a decorator motion that starts from rest with
/// θ3 = θ̇3 = θ̈3 = 0 (a jump in θ̈3 jumps the contact forces: it can lift a foot at t = 0).
pub fn smooth_fourier(amplitude: f64, omega: f64) -> Decorator {
    let h = std::f64::consts::FRAC_PI_2;
    Decorator::fourier(
        0.75 * amplitude,
        &[-amplitude, 0.25 * amplitude],
        &[omega, 2.0 * omega],
        &[h, h],
    )
}

/// A simulator set up through `WalkerSim::set_state` (feet projected, anchors pinned).
/// The stepladder without decorator standing on both feet at half-opening 0.26 rad (the
/// scenario hip-impulse schedules start from: lifts, touchdowns, sliding).
pub fn ladder_standing(method: Method) -> WalkerSim {
    sim_at(
        Params::stepladder().without_decorator(),
        ModelOptions::default(),
        method,
        [Contact::Stick, Contact::Stick],
        Vector5::new(0.0, 0.0, 0.26, -0.26, 0.0),
        Vector5::zeros(),
        Decorator::default(),
    )
}

/// The stepladder standing at half-opening 0.35 rad, rocked by its decorator (smooth Fourier
/// motion, amplitude 0.5 rad, 6 rad/s): sliding, liftoffs, touchdowns with drive impulses.
pub fn ladder_rocked(method: Method) -> WalkerSim {
    sim_at(
        Params::stepladder(),
        ModelOptions::default(),
        method,
        [Contact::Stick, Contact::Stick],
        Vector5::new(0.0, 0.0, 0.35, -0.35, 0.0),
        Vector5::zeros(),
        smooth_fourier(0.5, 6.0),
    )
}

pub fn sim_at(
    params: Params,
    opts: ModelOptions,
    method: Method,
    feet: [Contact; 2],
    q: Vector5<f64>,
    qd: Vector5<f64>,
    decorator: Decorator,
) -> WalkerSim {
    let mut sim = WalkerSim::new(params, opts, method);
    sim.walker.decorator = decorator;
    sim.set_state(feet, &q, &qd, 0.0);
    sim.set_decorator(decorator);
    sim
}

/// What caused a jump.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cause {
    /// A guard crossing located by the loop.
    Guard(GuardId),
    /// Δ_imp, applied from outside the loop.
    HipImpulse,
    /// The acceleration-level settle at the start of an advance (`WalkerSim::settle_contacts`).
    Settle,
}

/// One jump as the loop saw it.
#[derive(Clone, Copy, Debug)]
pub struct Jumped {
    pub cause: Cause,
    pub hip_impulse: Vector2<f64>,
    pub t: f64,
    pub mode_before: Mode,
    pub x_before: [f64; NX],
    pub mode_after: Mode,
    pub x_after: [f64; NX],
    pub event: Event,
    /// The jump ended the trajectory.
    pub terminal: bool,
}

/// The walker as a hybrid system that logs every jump (state before and after).
pub struct Tap<'a> {
    pub walker: &'a Walker,
    pub log: RefCell<Vec<Jumped>>,
    /// Integrate all NX components (ignore the walker's `active_len`).
    pub full_width: bool,
}

impl HybridSystem<NX> for Tap<'_> {
    type Mode = Mode;
    type Guard = GuardId;
    type Record = Event;
    type Aux = (ContactSolution, Angles);

    fn flow_aux(
        &self,
        mode: &Mode,
        t: f64,
        x: &[f64; NX],
        dx: &mut [f64; NX],
        aux: Option<&mut (ContactSolution, Angles)>,
    ) -> bool {
        self.walker.flow_aux(mode, t, x, dx, aux)
    }

    fn active_len(&self, mode: &Mode, t: f64, x: &[f64; NX]) -> usize {
        if self.full_width {
            NX
        } else {
            self.walker.active_len(mode, t, x)
        }
    }

    fn guards(&self, mode: &Mode) -> GuardSet<GuardId> {
        self.walker.guards(mode)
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
        self.walker.guard_values(mode, guards, t, x, aux, out)
    }

    fn guard_value(&self, mode: &Mode, guard: GuardId, t: f64, x: &[f64; NX]) -> f64 {
        self.walker.guard_value(mode, guard, t, x)
    }

    fn jump(&self, mode: &Mode, guard: GuardId, t: f64, x: &[f64; NX]) -> Jump<NX, Mode, Event> {
        let j = self.walker.jump(mode, guard, t, x);
        let (x_after, mode_after, event, terminal) = match &j {
            Jump::Continue { x, mode, record } => (*x, *mode, *record, false),
            Jump::Stop {
                x, mode, record, ..
            } => (*x, *mode, *record, true),
            Jump::Ignore => return j,
        };
        self.log.borrow_mut().push(Jumped {
            cause: Cause::Guard(guard),
            hip_impulse: Vector2::zeros(),
            t,
            mode_before: *mode,
            x_before: *x,
            mode_after,
            x_after,
            event,
            terminal,
        });
        j
    }

    fn after_step(
        &self,
        mode: &mut Mode,
        t: f64,
        x: &mut [f64; NX],
        aux: Option<&(ContactSolution, Angles)>,
    ) -> bool {
        self.walker.after_step(mode, t, x, aux)
    }
}

/// A walker driven through the generic loop with a [`Tap`] on its jumps.
pub struct TappedRun {
    pub walker: Walker,
    pub z: HybridState<NX, Mode>,
    pub integrator: Integrator,
    pub settings: LoopSettings,
    pub log: Vec<Jumped>,
    pub failure: Option<Failure>,
    /// See [`Tap::full_width`].
    pub full_width: bool,
}

impl TappedRun {
    /// Starts from a `WalkerSim`'s state (so the set-up is the simulator's own).
    pub fn from_sim(sim: &WalkerSim) -> Self {
        Self {
            walker: sim.walker,
            z: sim.z,
            integrator: Integrator::new(sim.integrator.method),
            settings: sim.settings,
            log: Vec::new(),
            failure: None,
            full_width: false,
        }
    }

    /// Advances by `duration` as `WalkerSim::advance` does (contacts settled first, then the
    /// generic loop); returns why the loop stopped.
    pub fn advance(&mut self, duration: f64) -> Stop {
        if self.failure.is_some() {
            return Stop::Terminal(0);
        }
        self.settle();
        if self.failure.is_some() {
            return Stop::Terminal(0);
        }
        let tap = Tap {
            walker: &self.walker,
            log: RefCell::new(Vec::new()),
            full_width: self.full_width,
        };
        let t_end = self.z.t + duration;
        let stop = advance(
            &tap,
            &mut self.z,
            t_end,
            &mut self.integrator,
            &self.settings,
            &mut GuardMemo::default(),
            |_| false,
        );
        self.log.extend(tap.log.into_inner());
        if let Stop::Terminal(code) = stop {
            self.failure = Failure::from_code(code);
        }
        stop
    }

    /// The simulator's own settle of the contact state (an input may have jumped).
    fn settle(&mut self) {
        let mut sim = WalkerSim::new(self.walker.params, self.walker.opts, self.integrator.method);
        sim.walker = self.walker;
        sim.z = self.z;
        sim.settle_contacts();
        for e in &sim.events {
            self.log.push(Jumped {
                cause: Cause::Settle,
                hip_impulse: Vector2::zeros(),
                t: self.z.t,
                mode_before: self.z.mode,
                x_before: self.z.x,
                mode_after: sim.z.mode,
                x_after: sim.z.x,
                event: *e,
                terminal: sim.status.is_some(),
            });
        }
        if sim.z.mode != self.z.mode {
            self.integrator.restart();
        }
        self.z = sim.z;
        self.failure = sim.status;
    }

    /// Δ_imp: a hip impulse P at the current time.
    pub fn hip_impulse(&mut self, impulse: Vector2<f64>) {
        let z = self.z;
        let r = self
            .walker
            .impulsive_event(&z.mode, z.t, &z.x, None, impulse);
        let (x_after, mode_after, event, terminal) = match r {
            Ok((x, m, e)) => (x, m, e, false),
            Err(b) => {
                self.failure = Some(b.0);
                (z.x, z.mode, b.1, true)
            }
        };
        self.log.push(Jumped {
            cause: Cause::HipImpulse,
            hip_impulse: impulse,
            t: z.t,
            mode_before: z.mode,
            x_before: z.x,
            mode_after,
            x_after,
            event,
            terminal,
        });
        if !terminal {
            self.z.x = x_after;
            self.z.mode = mode_after;
            self.integrator.restart();
        }
    }
}

/// "A", "B", "DS" or "flight" and each foot's state, for messages.
pub fn feet_name(feet: &[Contact; 2]) -> String {
    format!("[{}, {}]", feet[0].name(), feet[1].name())
}

/// The compass-gait options (legs alternate).
#[allow(dead_code)]
pub fn compass() -> ModelOptions {
    ModelOptions {
        gait: Gait::Compass,
        ..ModelOptions::default()
    }
}

/// Goswami's published post-impact state in our convention (MODEL.md §6): stance A.
#[allow(dead_code)]
pub fn goswami_start() -> (Vector5<f64>, Vector5<f64>) {
    (
        Vector5::new(0.0, 0.0, -0.2187, 0.3234, 0.0),
        Vector5::new(0.0, 0.0, 1.0918, 0.3772, 0.0),
    )
}

/// Goswami's compass gait from its published post-impact state, stance A.
#[allow(dead_code)]
pub fn goswami_sim(method: Method) -> WalkerSim {
    let (q, qd) = goswami_start();
    sim_at(
        Params::goswami(),
        compass(),
        method,
        [Contact::Stick, Contact::Off],
        q,
        qd,
        Decorator::default(),
    )
}
