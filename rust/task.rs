//! The RL task on top of the simulator (MODEL.md §5): actuation, observation, reward terms
//! with named weights, starting state and termination. One validated config.

use nalgebra::{Vector2, Vector4, Vector5};

use crate::hybrid::integrator::Method;
use crate::model::contact::Contact;
use crate::model::decorator::{Decorator, FourierMotion};
use crate::model::params::Params;
use crate::model::trig::Angles;
use crate::model::walker::{EventKind, Failure, Gait, ModelOptions};
use crate::poincare::compass_fixed_point;
use crate::rng::Rng;
use crate::sim::WalkerSim;
use crate::snapshot::{Reader, SnapshotError, Writer, SNAPSHOT_VERSION, SNAPSHOT_WORDS};

/// What the agent chooses each control step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Actuation {
    /// A hip impulse P = impulse_max · a, a ∈ [−1, 1]² (world frame), at the step's start.
    Impulse,
    /// The decorator motion: target angle θ3* = theta3_max · a (or θ̈3 = accel_max · a).
    Decorator,
}

/// How a decorator action is interpreted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecoratorAction {
    /// θ̈3 = ω²(θ3* − θ3) − 2ωθ̇3 with θ3* = theta3_max · a.
    Target,
    /// θ̈3 = accel_max · a.
    Accel,
    /// A residual on the open-loop gait `feedforward` θ_ff(t): δ* = theta3_max · a tracked by
    /// the critically damped drive around θ_ff (θ3 = θ_ff + δ); the observation gains the
    /// gait's phase (sin, cos of ω_1 t).
    Residual,
}

/// When the agent decides.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decision {
    /// Every `control_dt` seconds.
    Clock,
    /// Right after each touchdown (once per step of the gait), or after `max_stride_time`
    /// without one: the step-to-step (Poincaré) map becomes the agent's time step.
    Touchdown,
    /// Once per cycle of the six-phase stepper `stepper` (decorator, target action): the
    /// action corrects the cycle's six targets, the stepper runs them every `control_dt`
    /// until the cycle ends (the cycle map becomes the agent's time step).
    Cycle,
}

/// The six-phase decorator stepper of `Decision::Cycle`
/// (`stepladder_env.analysis.stepper`): phases lift B, swing B, settle B, lift A, swing A,
/// settle A; a lift phase ends when its foot is off the ground (or after `lift_timeout`,
/// passing to the other foot's lift), a swing phase when it is back, a settle phase after
/// its time (and, with `rest`, once both feet stick). One cycle is one pass 0 → 5.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepperConfig {
    /// The phases' drive targets θ3* [rad].
    pub targets: [f64; 6],
    /// Settle times of phases 2 and 5 [s].
    pub settle: [f64; 2],
    pub lift_timeout: f64,
    /// Settle phases also wait for both feet to stick (every cycle starts at rest).
    pub rest: bool,
    /// Cycle feedback: the lift-B target is targets[0] + clip(gain (θ1 − reference),
    /// ±max_correction), θ1 at the cycle's start (as observed, f32).
    pub gain: f64,
    pub reference: f64,
    pub max_correction: f64,
    /// θ3*_k = target_k + residual_max · a_k [rad], clipped to ±theta3_max.
    pub residual_max: f64,
    /// A cycle longer than this [s] ends the episode in failure `stuck`.
    pub max_cycle_time: f64,
}

impl Default for StepperConfig {
    /// `stepladder_env.analysis.stepper.PERIODIC`, the rest-gated controller of the open-loop
    /// periodic gait (the Python side passes its own record; this is the fallback).
    fn default() -> Self {
        Self {
            targets: [0.09666, 0.48419, 0.58185, 0.14339, 0.14076, 0.19777],
            settle: [0.77486, 0.63683],
            lift_timeout: 1.5,
            rest: true,
            gain: 0.0,
            reference: 0.0,
            max_correction: 1.0,
            residual_max: 0.1,
            max_cycle_time: 10.0,
        }
    }
}

impl StepperConfig {
    /// The lift-B target of a cycle starting at opening θ1 [rad].
    pub fn lift_target(&self, theta1: f64) -> f64 {
        let du = self.gain * (theta1 - self.reference);
        self.targets[0] + du.clamp(-self.max_correction, self.max_correction)
    }

    /// The phase after a control period (`stepper.next_phase`), `t_in` [s] spent in `phase`.
    pub fn next_phase(&self, phase: usize, t_in: f64, off: [bool; 2], at_rest: bool) -> usize {
        let (off_a, off_b) = (off[0], off[1]);
        match phase {
            0 if t_in > self.lift_timeout => 3,
            0 if off_b => 1,
            1 if !off_b => 2,
            2 if t_in >= self.settle[0] - 1e-9 && at_rest => 3,
            3 if t_in > self.lift_timeout => 0,
            3 if off_a => 4,
            4 if !off_a => 5,
            5 if t_in >= self.settle[1] - 1e-9 && at_rest => 0,
            p => p,
        }
    }
}

/// Starting state distribution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Init {
    /// Standing at rest on both feet with half-opening `stance_half_angle` (± noise).
    Stand,
    /// On the passive compass gait's fixed point (Goswami), right after a touchdown (± noise).
    Goswami,
}

/// Reward weights: r = w_progress·Δs − w_energy·E_step/(M g) − w_fall·[failed] + w_alive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardWeights {
    /// Per metre of hip progress along the slope [1/m].
    pub progress: f64,
    /// Per metre of "energy distance" E/(M g) (their ratio is the cost of transport) [1/m].
    pub energy: f64,
    /// Once, on a failure [–].
    pub fall: f64,
    /// Each step survived [–].
    pub alive: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self {
            progress: 1.0,
            energy: 1.0,
            fall: 1.0,
            alive: 0.0,
        }
    }
}

/// The task config. Units on every field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskConfig {
    pub params: Params,
    pub model: ModelOptions,
    pub method: Method,
    pub actuation: Actuation,
    pub init: Init,
    /// Control period [s].
    pub control_dt: f64,
    /// P_max [N s].
    pub impulse_max: f64,
    /// θ3_max [rad].
    pub theta3_max: f64,
    /// Drive bandwidth ω [rad/s] of the critically damped target tracking.
    pub drive_omega: f64,
    pub decorator_action: DecoratorAction,
    /// θ̈3 bound [rad/s²] of `DecoratorAction::Accel`.
    pub accel_max: f64,
    /// The open-loop decorator gait of `DecoratorAction::Residual` (its ramp starts at the
    /// reset, t = 0).
    pub feedforward: FourierMotion,
    /// Half-opening of the standing start [rad].
    pub stance_half_angle: f64,
    /// Scale of the uniform reset noise on angles [rad] and rates [rad/s].
    pub reset_noise: f64,
    pub weights: RewardWeights,
    /// Events allowed per control step before failure `event_cap`.
    pub max_events: usize,
    pub decision: Decision,
    /// With `Decision::Touchdown`: the longest step [s] before the agent decides anyway.
    pub max_stride_time: f64,
    /// With `Decision::Cycle`: the stepper the agent corrects.
    pub stepper: StepperConfig,
}

/// A config value failed validation.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigError {
    pub field: &'static str,
    pub message: String,
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "config `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for ConfigError {}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            params: Params::stepladder().without_decorator(),
            model: ModelOptions::default(),
            method: Method::default(),
            actuation: Actuation::Impulse,
            init: Init::Stand,
            control_dt: 0.05,
            impulse_max: 3.0,
            theta3_max: 1.2,
            drive_omega: 15.0,
            decorator_action: DecoratorAction::Target,
            feedforward: FourierMotion::default(),
            accel_max: 100.0,
            stance_half_angle: 0.35,
            reset_noise: 0.01,
            weights: RewardWeights::default(),
            max_events: 64,
            decision: Decision::Clock,
            max_stride_time: 2.0,
            stepper: StepperConfig::default(),
        }
    }
}

impl TaskConfig {
    /// The passive compass walker's task (CompassGait-v0's model): Goswami's parameters, the
    /// compass gait, each episode starting on its period-one cycle; the rest the defaults.
    pub fn goswami_compass() -> Self {
        Self {
            params: Params::goswami(),
            model: ModelOptions {
                gait: Gait::Compass,
                ..ModelOptions::default()
            },
            init: Init::Goswami,
            ..Self::default()
        }
    }
}

/// Observation entries of every task ([`OBS_NAMES`]); the residual decorator task appends the
/// gait's phase ([`PHASE_NAMES`]), up to [`MAX_OBS_DIM`].
pub const OBS_DIM: usize = 14;
pub const PHASE_NAMES: [&str; 2] = ["phase_sin", "phase_cos"];
pub const MAX_OBS_DIM: usize = OBS_DIM + 2;

/// Names of the observation entries (units in the Python docs).
pub const OBS_NAMES: [&str; OBS_DIM] = [
    "theta1",
    "theta2",
    "theta3",
    "theta1_dot",
    "theta2_dot",
    "theta3_dot",
    "hip_v_t",
    "hip_v_n",
    "h_foot_a",
    "h_foot_b",
    "contact_a",
    "contact_b",
    "slide_a",
    "slide_b",
];

impl TaskConfig {
    /// Observation entries: 14, or 16 with the residual decorator action's phase.
    pub fn obs_dim(&self) -> usize {
        if self.has_phase() {
            MAX_OBS_DIM
        } else {
            OBS_DIM
        }
    }

    /// Names of the observation entries.
    pub fn obs_names(&self) -> Vec<&'static str> {
        let mut v = OBS_NAMES.to_vec();
        if self.has_phase() {
            v.extend(PHASE_NAMES);
        }
        v
    }

    fn has_phase(&self) -> bool {
        self.actuation == Actuation::Decorator && self.decorator_action == DecoratorAction::Residual
    }

    pub fn act_dim(&self) -> usize {
        match (self.actuation, self.decision) {
            (Actuation::Impulse, _) => 2,
            (Actuation::Decorator, Decision::Cycle) => 6,
            (Actuation::Decorator, _) => 1,
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        self.params.validate().map_err(|e| ConfigError {
            field: e.field,
            message: e.to_string(),
        })?;
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError {
                    field,
                    message: format!("must be finite and > 0, got {v}"),
                })
            }
        };
        let nonneg = |field: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ConfigError {
                    field,
                    message: format!("must be finite and >= 0, got {v}"),
                })
            }
        };
        positive("control_dt", self.control_dt)?;
        positive("max_stride_time", self.max_stride_time)?;
        if self.max_stride_time > 10.0 {
            return Err(ConfigError {
                field: "max_stride_time",
                message: format!("must be <= 10 s, got {}", self.max_stride_time),
            });
        }
        // One control step is one call of the simulator: bounded, never a hang.
        if self.control_dt > 10.0 {
            return Err(ConfigError {
                field: "control_dt",
                message: format!("must be <= 10 s, got {}", self.control_dt),
            });
        }
        nonneg("impulse_max", self.impulse_max)?;
        nonneg("theta3_max", self.theta3_max)?;
        positive("drive_omega", self.drive_omega)?;
        nonneg("accel_max", self.accel_max)?;
        nonneg("reset_noise", self.reset_noise)?;
        if self.has_phase() {
            let ff = &self.feedforward;
            let finite = std::iter::once(ff.offset)
                .chain(ff.amp[..ff.n].iter().copied())
                .chain(ff.omega[..ff.n].iter().copied())
                .chain(ff.phase[..ff.n].iter().copied())
                .all(f64::is_finite);
            let valid =
                ff.n > 0 && finite && ff.omega[0] > 0.0 && ff.ramp.is_finite() && ff.ramp >= 0.0;
            if !valid {
                return Err(ConfigError {
                    field: "feedforward",
                    message: "decorator_action 'residual' needs a feed-forward gait: finite \
                              offset, amp, omega, phase with at least one harmonic, omega[0] > 0 \
                              [rad/s] (its phase is observed), ramp ≥ 0 [s]"
                        .into(),
                });
            }
        }
        if !(self.stance_half_angle.is_finite()
            && self.stance_half_angle > 0.0
            && self.stance_half_angle < 1.4)
        {
            return Err(ConfigError {
                field: "stance_half_angle",
                message: format!("must be in (0, 1.4) rad, got {}", self.stance_half_angle),
            });
        }
        if !(self.model.fall_height.is_finite() && (0.0..1.0).contains(&self.model.fall_height)) {
            return Err(ConfigError {
                field: "fall_height",
                message: "must be in [0, 1) (fraction of l)".into(),
            });
        }
        for (f, v) in [
            ("w_progress", self.weights.progress),
            ("w_energy", self.weights.energy),
            ("w_fall", self.weights.fall),
            ("w_alive", self.weights.alive),
        ] {
            if !v.is_finite() {
                return Err(ConfigError {
                    field: f,
                    message: format!("must be finite, got {v}"),
                });
            }
        }
        match self.method {
            Method::Dopri5 { rtol, atol, h_max } | Method::Dop853 { rtol, atol, h_max } => {
                positive("rtol", rtol)?;
                positive("atol", atol)?;
                positive("h_max", h_max)?;
            }
            Method::Rk4 { h } => positive("rk4_h", h)?,
        }
        if self.actuation == Actuation::Decorator && !self.params.has_decorator() {
            return Err(ConfigError {
                field: "actuation",
                message: "'decorator' needs m_torso > 0".into(),
            });
        }
        if self.decision == Decision::Cycle {
            self.validate_stepper()?;
        }
        if self.init == Init::Goswami && self.model.gait != Gait::Compass {
            return Err(ConfigError {
                field: "init",
                message: "'goswami' needs gait 'compass'".into(),
            });
        }
        Ok(())
    }

    fn validate_stepper(&self) -> Result<(), ConfigError> {
        let err = |field: &'static str, message: String| Err(ConfigError { field, message });
        if self.actuation != Actuation::Decorator
            || self.decorator_action != DecoratorAction::Target
        {
            return err(
                "decision",
                "'cycle' needs actuation 'decorator' with decorator_action 'target'".into(),
            );
        }
        let st = &self.stepper;
        if !st
            .targets
            .iter()
            .all(|t| t.is_finite() && t.abs() <= self.theta3_max)
        {
            return err(
                "stepper",
                format!(
                    "targets must be finite and within ±theta3_max = {} rad",
                    self.theta3_max
                ),
            );
        }
        let finite = [st.gain, st.reference, st.max_correction]
            .iter()
            .all(|v| v.is_finite());
        let settle = st.settle.iter().all(|v| v.is_finite() && *v >= 0.0);
        if !(finite
            && settle
            && st.max_correction >= 0.0
            && st.lift_timeout.is_finite()
            && st.lift_timeout > 0.0)
        {
            return err(
                "stepper",
                "needs finite gain and reference, max_correction >= 0, settle times >= 0 [s], \
                 lift_timeout > 0 [s]"
                    .into(),
            );
        }
        if !(st.residual_max.is_finite() && st.residual_max > 0.0) {
            return err(
                "residual_max",
                format!("must be finite and > 0 [rad], got {}", st.residual_max),
            );
        }
        if !(st.max_cycle_time.is_finite() && st.max_cycle_time > 0.0 && st.max_cycle_time <= 60.0)
        {
            return err(
                "max_cycle_time",
                format!("must be in (0, 60] s, got {}", st.max_cycle_time),
            );
        }
        Ok(())
    }

    /// The section state (θ_st, θ_sw, θ̇_st, θ̇_sw) of the passive compass gait for these
    /// parameters (Newton from Goswami's published point), if it exists. A property of the
    /// parameters, not of the task's integrator: found with a tight one (Newton's 1e-11
    /// residual is out of reach of a coarse fixed-step method's map).
    pub fn compass_start(&self) -> Option<Vector4<f64>> {
        let guess = Vector4::new(-0.2187, 0.3234, 1.0918, 0.3772);
        let tight = Method::Dopri5 {
            rtol: 1e-11,
            atol: 1e-12,
            h_max: 0.01,
        };
        compass_fixed_point(&self.params, tight, &guess).map(|f| f.x)
    }
}

/// Per-env episode bookkeeping of the task.
#[derive(Clone, Debug)]
pub struct TaskEnv {
    pub sim: WalkerSim,
    pub rng: Rng,
    /// Hip s at the episode start [m].
    s0: f64,
    /// Hip s at the end of the previous step [m].
    s_prev: f64,
    /// Input energy so far this episode [J].
    pub energy: f64,
    /// Energy counter of the ledger at the previous step [J].
    e_prev: f64,
    /// ω_1 of the residual task's feed-forward gait (its phase ω_1 t is observed) [rad/s].
    phase_rate: f64,
}

/// One step's outputs for one env.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOut {
    pub reward: f64,
    pub terminated: bool,
    pub progress: f64,
    pub energy_step: f64,
    pub reward_progress: f64,
    pub reward_energy: f64,
    pub reward_fall: f64,
    pub reward_alive: f64,
    pub distance: f64,
    pub x_position: f64,
    pub energy: f64,
    pub cost_of_transport: f64,
    pub failure: u8,
    pub n_events: u32,
    /// The state after the step (filled on the worker thread, so the bindings build their
    /// info arrays from this compact array instead of a serial pass over the envs).
    pub t: f64,
    pub q: [f64; 5],
    pub qd: [f64; 5],
    /// Contact codes of feet A, B ([`Contact::code`]).
    pub feet: [u8; 2],
    /// 0 flight, 1 on A, 2 on B, 3 double support.
    pub support: u8,
}

impl TaskEnv {
    pub fn new(cfg: &TaskConfig, seed: u64) -> Self {
        let mut sim = WalkerSim::new(cfg.params, cfg.model, cfg.method);
        sim.settings.max_events = cfg.max_events;
        Self {
            sim,
            rng: Rng::new(seed),
            s0: 0.0,
            s_prev: 0.0,
            energy: 0.0,
            e_prev: 0.0,
            phase_rate: if cfg.has_phase() {
                cfg.feedforward.omega[0]
            } else {
                0.0
            },
        }
    }

    fn hip_s(&self) -> f64 {
        self.sim.walker.ground.along(&self.sim.hip().0)
    }

    /// Input energy counted by the task: what the drive and the impulses cost [J].
    fn energy_counter(&self) -> f64 {
        let l = self.sim.ledger();
        l.drive_work_abs + l.hip_work_abs
    }

    /// Draws a starting state (the only place the RNG is used).
    pub fn reset(
        &mut self,
        cfg: &TaskConfig,
        compass_start: Option<Vector4<f64>>,
        seed: Option<u64>,
    ) {
        if let Some(s) = seed {
            self.rng = Rng::new(s);
        }
        let noise = cfg.reset_noise;
        let gamma = cfg.params.slope;
        match (cfg.init, compass_start) {
            (Init::Goswami, Some(x)) => {
                let th_st = x[0] + noise * self.rng.symmetric();
                let q = Vector5::new(0.0, 0.0, th_st, 2.0 * gamma - th_st, 0.0);
                let qd = Vector5::new(
                    0.0,
                    0.0,
                    x[2] + noise * self.rng.symmetric(),
                    x[3] + noise * self.rng.symmetric(),
                    0.0,
                );
                self.sim
                    .set_state([Contact::Stick, Contact::Off], &q, &qd, 0.0);
            }
            _ => {
                let alpha = cfg.stance_half_angle + noise * self.rng.symmetric();
                let th3 = noise * self.rng.symmetric();
                let mut q = Vector5::new(0.0, 0.0, gamma + alpha, gamma - alpha, th3);
                let mut qd = Vector5::zeros();
                if cfg.has_phase() {
                    // On the gait's motion at t = 0 (at rest at its offset when it ramps in),
                    // the residual δ = th3.
                    let (th, thd) = cfg.feedforward.exact(0.0);
                    q[4] += th;
                    qd[4] = thd;
                }
                self.sim
                    .set_state([Contact::Stick, Contact::Stick], &q, &qd, 0.0);
            }
        }
        self.sim.set_decorator(match cfg.decorator_action {
            DecoratorAction::Target => Decorator::Track {
                target: self.sim.q()[4],
                omega: cfg.drive_omega,
            },
            DecoratorAction::Accel => Decorator::Accel { value: 0.0 },
            DecoratorAction::Residual => Decorator::Residual {
                base: cfg.feedforward,
                target: self.sim.q()[4] - cfg.feedforward.exact(self.sim.z.t).0,
                omega: cfg.drive_omega,
            },
        });
        self.sim.reset_ledger();
        self.s0 = self.hip_s();
        self.s_prev = self.s0;
        self.energy = 0.0;
        self.e_prev = 0.0;
    }

    /// Writes a bit-exact snapshot of the env into `out` (length [`SNAPSHOT_WORDS`]).
    pub fn snapshot(&self, out: &mut [u64]) {
        let mut w = Writer::new(out);
        w.word(SNAPSHOT_VERSION);
        self.sim.write_snapshot(&mut w);
        for v in self.rng.state() {
            w.word(v);
        }
        for v in [self.s0, self.s_prev, self.energy, self.e_prev] {
            w.f64(v);
        }
        debug_assert_eq!(w.written(), SNAPSHOT_WORDS);
    }

    /// Restores a snapshot; the env is unchanged if it is invalid.
    pub fn restore(&mut self, data: &[u64]) -> Result<(), SnapshotError> {
        if data.len() != SNAPSHOT_WORDS {
            return Err(SnapshotError(format!(
                "{} words, expected {SNAPSHOT_WORDS}",
                data.len()
            )));
        }
        let mut r = Reader::new(data);
        let version = r.word();
        if version != SNAPSHOT_VERSION {
            return Err(SnapshotError(format!(
                "version {version}, expected {SNAPSHOT_VERSION}"
            )));
        }
        let mut sim = self.sim.clone();
        sim.read_snapshot(&mut r)?;
        let rng = Rng::from_state([r.word(), r.word(), r.word(), r.word()]);
        let c = [r.f64(), r.f64(), r.f64(), r.f64()];
        self.sim = sim;
        self.rng = rng;
        (self.s0, self.s_prev, self.energy, self.e_prev) = (c[0], c[1], c[2], c[3]);
        Ok(())
    }

    /// The observation (f32 only here, at the boundary).
    pub fn observe(&self, out: &mut [f32]) {
        self.observe_at(&crate::model::walker::angles(&self.sim.z.x), out);
    }

    /// [`TaskEnv::observe`] with the current state's trigonometry at hand.
    fn observe_at(&self, ang: &Angles, out: &mut [f32]) {
        let q = self.sim.q();
        let qd = self.sim.qd();
        let x = &self.sim.z.x;
        let (_, v_hip) = self.sim.hip_at(ang.s[0], ang.c[0]);
        let gr = &self.sim.walker.ground;
        let (h_a, h_b, _, _) = self.sim.walker.heights_at(x, ang);
        let feet = self.sim.z.mode.feet;
        let slide = |c: Contact| match c {
            Contact::Slide(s) => f64::from(s),
            _ => 0.0,
        };
        let vals = [
            q[2],
            q[3],
            q[4],
            qd[2],
            qd[3],
            qd[4],
            gr.t.dot(&v_hip),
            gr.n.dot(&v_hip),
            h_a,
            h_b,
            f64::from(u8::from(feet[0].on_ground())),
            f64::from(u8::from(feet[1].on_ground())),
            slide(feet[0]),
            slide(feet[1]),
        ];
        for (o, v) in out.iter_mut().zip(vals) {
            *o = v as f32;
        }
        if out.len() > OBS_DIM {
            // The residual task: the feed-forward gait's phase ω_1 t.
            let phase = self.phase_rate * self.sim.z.t;
            out[OBS_DIM] = phase.sin() as f32;
            out[OBS_DIM + 1] = phase.cos() as f32;
        }
    }

    /// One control step: apply the (clipped) action, advance by control_dt, score it.
    pub fn step(&mut self, cfg: &TaskConfig, action: &[f64]) -> StepOut {
        self.step_scored(cfg, action).0
    }

    /// [`TaskEnv::step`], then the observation after it into `obs` (the batch's call: one
    /// trigonometry of the new state serves the score and the observation).
    pub fn step_observe(&mut self, cfg: &TaskConfig, action: &[f64], obs: &mut [f32]) -> StepOut {
        let (out, ang) = self.step_scored(cfg, action);
        self.observe_at(&ang, obs);
        out
    }

    /// [`TaskEnv::reset`] (from the env's own random stream) and its observation, in place of
    /// a step: what a vector env's autoreset does in the step after an episode ended. The
    /// output is the fresh state's (no reward, not terminated).
    pub fn reset_observe(
        &mut self,
        cfg: &TaskConfig,
        compass_start: Option<Vector4<f64>>,
        obs: &mut [f32],
    ) -> StepOut {
        self.reset(cfg, compass_start, None);
        self.observe(obs);
        StepOut {
            t: self.sim.z.t,
            q: self.sim.q().into(),
            qd: self.sim.qd().into(),
            feet: self.sim.z.mode.feet.map(Contact::code),
            support: support_code(self.sim.z.mode.feet),
            ..StepOut::default()
        }
    }

    /// One cycle of the stepper with its targets corrected by `a` (clipped to [−1, 1]).
    fn run_cycle(&mut self, cfg: &TaskConfig, a: &[f64; 6]) {
        let st = &cfg.stepper;
        // θ1 as the policy observed it (the observation is f32).
        let theta1 = f64::from(self.sim.q()[2] as f32);
        let mut targets = st.targets;
        targets[0] = st.lift_target(theta1);
        for (t, ak) in targets.iter_mut().zip(a) {
            *t = (*t + st.residual_max * ak).clamp(-cfg.theta3_max, cfg.theta3_max);
        }
        let limit = (st.max_cycle_time / cfg.control_dt).round().max(1.0) as usize;
        let (mut phase, mut t_in) = (0usize, 0.0);
        for _ in 0..limit {
            self.sim.walker.decorator = Decorator::Track {
                target: targets[phase],
                omega: cfg.drive_omega,
            };
            self.sim.advance(cfg.control_dt);
            if self.sim.status.is_some() {
                return;
            }
            t_in += cfg.control_dt;
            let feet = self.sim.z.mode.feet;
            let at_rest = !st.rest || feet.iter().all(|f| *f == Contact::Stick);
            let off = feet.map(|f| !f.on_ground());
            let next = st.next_phase(phase, t_in, off, at_rest);
            if next != phase {
                t_in = 0.0;
            }
            let wrapped = phase == 5 && next == 0;
            phase = next;
            if wrapped {
                return;
            }
        }
        self.sim.status = Some(Failure::Stuck);
    }

    fn step_scored(&mut self, cfg: &TaskConfig, action: &[f64]) -> (StepOut, Angles) {
        self.sim.clear_events();
        let clip = |v: f64| if v.is_nan() { 0.0 } else { v.clamp(-1.0, 1.0) };
        match cfg.actuation {
            Actuation::Impulse => {
                let p = Vector2::new(clip(action[0]), clip(action[1])) * cfg.impulse_max;
                self.sim.apply_hip_impulse(p);
            }
            Actuation::Decorator if cfg.decision == Decision::Cycle => {}
            Actuation::Decorator => {
                let a = clip(action[0]);
                self.sim.walker.decorator = match cfg.decorator_action {
                    DecoratorAction::Target => Decorator::Track {
                        target: cfg.theta3_max * a,
                        omega: cfg.drive_omega,
                    },
                    DecoratorAction::Accel => Decorator::Accel {
                        value: cfg.accel_max * a,
                    },
                    DecoratorAction::Residual => Decorator::Residual {
                        base: cfg.feedforward,
                        target: cfg.theta3_max * a,
                        omega: cfg.drive_omega,
                    },
                };
            }
        }
        if self.sim.status.is_none() {
            match cfg.decision {
                Decision::Clock => {
                    self.sim.advance(cfg.control_dt);
                }
                Decision::Touchdown => {
                    self.sim
                        .advance_until(cfg.max_stride_time, |e| e.kind == EventKind::Touchdown);
                }
                Decision::Cycle => {
                    let a: [f64; 6] = std::array::from_fn(|k| clip(action[k]));
                    self.run_cycle(cfg, &a);
                }
            }
        }
        let ang = self.sim.state_angles();
        let (hip, _) = self.sim.hip_at(ang.s[0], ang.c[0]);
        let s = self.sim.walker.ground.along(&hip);
        let e = self.energy_counter();
        let progress = s - self.s_prev;
        let energy_step = e - self.e_prev;
        self.s_prev = s;
        self.e_prev = e;
        self.energy += energy_step;
        let mg = cfg.params.total_mass() * cfg.params.g;
        let failed = self.sim.status.is_some();
        let w = &cfg.weights;
        let reward_progress = w.progress * progress;
        let reward_energy = -w.energy * energy_step / mg;
        let reward_fall = if failed { -w.fall } else { 0.0 };
        let reward_alive = if failed { 0.0 } else { w.alive };
        let distance = s - self.s0;
        let out = StepOut {
            reward: reward_progress + reward_energy + reward_fall + reward_alive,
            terminated: failed,
            progress,
            energy_step,
            reward_progress,
            reward_energy,
            reward_fall,
            reward_alive,
            distance,
            x_position: hip[0],
            energy: self.energy,
            cost_of_transport: if distance > 1e-9 {
                self.energy / (mg * distance)
            } else {
                f64::INFINITY
            },
            failure: self.sim.status.map_or(0, |f| f as u8),
            n_events: self.sim.events.len() as u32,
            t: self.sim.z.t,
            q: self.sim.q().into(),
            qd: self.sim.qd().into(),
            feet: self.sim.z.mode.feet.map(Contact::code),
            support: support_code(self.sim.z.mode.feet),
        };
        (out, ang)
    }
}

/// 0 flight, 1 on A, 2 on B, 3 double support.
pub fn support_code(feet: [Contact; 2]) -> u8 {
    u8::from(feet[0].on_ground()) | (u8::from(feet[1].on_ground()) << 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A restored snapshot continues bit-for-bit, through impulses, slides and touchdowns.
    #[test]
    fn snapshot_continues_bit_for_bit() {
        let cfg = TaskConfig::default();
        let mut a = TaskEnv::new(&cfg, 3);
        a.reset(&cfg, None, None);
        let mut rng = Rng::new(9);
        let mut actions: Vec<[f64; 2]> = (0..60)
            .map(|_| [0.2 * rng.symmetric(), -0.3 * rng.uniform()])
            .collect();
        actions[0] = [0.5, -0.5];
        for act in &actions[..20] {
            a.step(&cfg, act);
        }
        let mut snap = vec![0u64; SNAPSHOT_WORDS];
        a.snapshot(&mut snap);
        let mut b = TaskEnv::new(&cfg, 99);
        b.restore(&snap).unwrap();
        for act in &actions[20..] {
            let (oa, ob) = (a.step(&cfg, act), b.step(&cfg, act));
            assert_eq!(oa, ob);
            assert_eq!(a.sim.z.x, b.sim.z.x);
        }
        let mut bad = snap.clone();
        bad[0] = 77;
        assert!(b.restore(&bad).is_err());
        assert!(b.restore(&snap[1..]).is_err());
    }

    /// The debug-build physics guards (energy ledger closes, feet pushed by the ground) hold
    /// on random-action rollouts of both actuation modes: no spurious `numerical` endings.
    #[test]
    fn physics_guards_hold_on_random_rollouts() {
        let impulse = TaskConfig::default();
        let decorator = TaskConfig {
            params: Params::stepladder(),
            actuation: Actuation::Decorator,
            ..TaskConfig::default()
        };
        let mut endings = std::collections::BTreeMap::new();
        for cfg in [impulse, decorator] {
            for seed in 0..6u64 {
                let mut env = TaskEnv::new(&cfg, seed);
                env.reset(&cfg, None, None);
                let mut rng = Rng::new(100 + seed);
                for _ in 0..80 {
                    let a = [0.5 * rng.symmetric(), -0.5 * rng.uniform()];
                    let out = env.step(&cfg, &a[..cfg.act_dim()]);
                    if out.terminated {
                        *endings.entry(out.failure).or_insert(0) += 1;
                        assert_ne!(out.failure, crate::model::walker::Failure::Numerical as u8);
                        env.reset(&cfg, None, None);
                    } else {
                        // The guard itself, in any build (debug builds also run it inside
                        // every advance).
                        assert!(env.sim.physics_consistent());
                    }
                }
            }
        }
        println!("endings by failure code: {endings:?}");
    }

    /// In debug builds an env whose physics guard fails ends with `numerical`: here a ledger
    /// made inconsistent through a snapshot (E0 off by 1 kJ).
    #[cfg(debug_assertions)]
    #[test]
    fn a_violated_physics_guard_ends_the_episode_as_numerical() {
        let cfg = TaskConfig::default();
        let mut env = TaskEnv::new(&cfg, 0);
        env.reset(&cfg, None, None);
        let mut snap = vec![0u64; SNAPSHOT_WORDS];
        env.snapshot(&mut snap);
        // Word of E0: version, t, x (NX), feet, armed, anchors (4), violating, h, ledger (6).
        let e0_word = 1 + 1 + crate::model::walker::NX + 2 + 2 + 4 + 2 + 1 + 6;
        snap[e0_word] = (f64::from_bits(snap[e0_word]) + 1000.0).to_bits();
        env.restore(&snap).unwrap();
        let out = env.step(&cfg, &[0.0, 0.0]);
        assert!(out.terminated);
        assert_eq!(out.failure, crate::model::walker::Failure::Numerical as u8);
    }

    /// Deciding at each touchdown: on the passive compass gait every step is one gait step,
    /// ending right after its touchdown, and lasts the published period.
    /// The stepladder with the decorator on leg B deciding once per cycle of the periodic
    /// stepper (StepladderStepper-v0's task).
    fn cycle_task() -> TaskConfig {
        TaskConfig {
            params: Params::stepladder(),
            model: ModelOptions {
                mount: crate::model::dynamics::DecoratorMount::LegB,
                ..ModelOptions::default()
            },
            actuation: Actuation::Decorator,
            control_dt: 0.02,
            theta3_max: 1.5,
            reset_noise: 0.0,
            decision: Decision::Cycle,
            ..TaskConfig::default()
        }
    }

    /// Each decision is one cycle: it lifts and places both feet, ends at rest (both feet
    /// sticking) on the control grid, and the hip advances.
    #[test]
    fn cycle_decisions_step_both_feet_and_end_at_rest() {
        let cfg = cycle_task();
        assert_eq!(cfg.act_dim(), 6);
        cfg.validate().unwrap();
        let mut env = TaskEnv::new(&cfg, 0);
        env.reset(&cfg, None, None);
        let mut t_prev = env.sim.z.t;
        for _ in 0..4 {
            let out = env.step(&cfg, &[0.0; 6]);
            assert!(!out.terminated);
            assert!(out.progress > 0.05, "progress {}", out.progress);
            assert_eq!(env.sim.z.mode.feet, [Contact::Stick, Contact::Stick]);
            let periods = (env.sim.z.t - t_prev) / cfg.control_dt;
            assert!((periods - periods.round()).abs() < 1e-6 && periods > 50.0);
            for foot in [0, 1] {
                let lands = |e: &crate::model::walker::Event| {
                    e.kind == EventKind::Touchdown && e.foot == Some(foot)
                };
                assert!(env.sim.events.iter().any(lands), "foot {foot} lands");
            }
            t_prev = env.sim.z.t;
        }
    }

    /// A cycle that cannot end in time is the task's failure `stuck`, with the fall penalty.
    #[test]
    fn a_cycle_past_max_cycle_time_is_stuck() {
        let mut cfg = cycle_task();
        cfg.stepper.max_cycle_time = 1.0;
        let mut env = TaskEnv::new(&cfg, 0);
        env.reset(&cfg, None, None);
        let out = env.step(&cfg, &[0.0; 6]);
        assert!(out.terminated);
        assert_eq!(out.failure, Failure::Stuck as u8);
        assert_eq!(out.reward_fall, -cfg.weights.fall);
        assert!((env.sim.z.t - 1.0).abs() < 1e-9);
        let bad = TaskConfig {
            decorator_action: DecoratorAction::Accel,
            ..cycle_task()
        };
        assert_eq!(bad.validate().unwrap_err().field, "decision");
    }

    #[test]
    fn touchdown_decisions_step_once_per_gait_step() {
        let cfg = TaskConfig {
            reset_noise: 0.0,
            decision: Decision::Touchdown,
            ..TaskConfig::goswami_compass()
        };
        let start = cfg.compass_start();
        let mut env = TaskEnv::new(&cfg, 0);
        env.reset(&cfg, start, None);
        let mut t_prev = env.sim.z.t;
        for _ in 0..5 {
            let out = env.step(&cfg, &[0.0, 0.0]);
            assert!(!out.terminated);
            let tds: Vec<_> = env
                .sim
                .events
                .iter()
                .filter(|e| e.kind == EventKind::Touchdown)
                .collect();
            assert_eq!(tds.len(), 1);
            assert_eq!(env.sim.z.t, tds[0].t, "the step ends at the touchdown");
            assert!(
                (env.sim.z.t - t_prev - 0.73435).abs() < 1e-4,
                "step time {}",
                env.sim.z.t - t_prev
            );
            t_prev = env.sim.z.t;
        }
    }

    /// The stick model's friction policies on a decorator-rocked ladder (which under Coulomb
    /// slides first): `flag` records the cone's crossings and keeps sticking; `fail` ends in
    /// `slip` at the first one.
    #[test]
    fn stick_model_friction_policies() {
        use crate::model::walker::{ContactModel, Failure, FrictionPolicy};
        let run = |friction| {
            let opts = ModelOptions {
                contact: ContactModel::Stick,
                friction,
                ..ModelOptions::default()
            };
            let mut sim = WalkerSim::new(Params::stepladder(), opts, Method::default());
            let q = Vector5::new(0.0, 0.0, 0.35, -0.35, 0.0);
            sim.set_state([Contact::Stick, Contact::Stick], &q, &Vector5::zeros(), 0.0);
            // θ3 = 0.3 (3/4 − cos 15t + cos 30t / 4): starts at rest with θ̈3 = 0.
            let h = std::f64::consts::FRAC_PI_2;
            sim.set_decorator(Decorator::fourier(
                0.225,
                &[-0.3, 0.075],
                &[15.0, 30.0],
                &[h, h],
            ));
            let mut kinds = Vec::new();
            for _ in 0..40 {
                sim.clear_events();
                sim.advance(0.01);
                kinds.extend(sim.events.iter().map(|e| e.kind));
                if sim.status.is_some() {
                    break;
                }
            }
            (sim.status, kinds)
        };
        // `flag` goes on through the violation; when a foot's λ_n then reaches zero while it
        // still needs a tangential force, neither sticking (it would pull) nor leaving (it
        // would accelerate into the ground) is consistent: the contact must slide, `slip`,
        // later than `fail`'s.
        let (status, kinds) = run(FrictionPolicy::Flag);
        let violation = kinds
            .iter()
            .position(|k| *k == EventKind::FrictionViolation)
            .unwrap_or_else(|| panic!("{kinds:?}"));
        assert!(
            status != Some(Failure::Slip) || kinds.len() > violation + 1,
            "{kinds:?}"
        );
        let (status, fail_kinds) = run(FrictionPolicy::Fail);
        assert_eq!(status, Some(Failure::Slip), "{fail_kinds:?}");
        assert!(!fail_kinds.contains(&EventKind::FrictionViolation));
        assert!(fail_kinds.len() < kinds.len());
    }
}
