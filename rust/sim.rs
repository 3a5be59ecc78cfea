//! One simulated walker: the hybrid system, its hybrid state ζ, the integrator and the energy
//! ledger. Everything the batch and the Python `Simulator` need for one environment.

use nalgebra::{Vector2, Vector5};

use crate::hybrid::integrator::{Integrator, Method};
use crate::hybrid::simulate::{advance, GuardMemo, HybridState, LoopSettings, Stop};
use crate::hybrid::{same_bits, HybridSystem};
use crate::model::contact::{Contact, ContactSolution};
use crate::model::decorator::Decorator;
use crate::model::dynamics::potential_energy;
use crate::model::params::Params;
use crate::model::trig::Angles;
use crate::model::walker::{
    angles, q_of, qd_of, Event, EventKind, Failure, GuardId, Mode, ModelOptions, Walker, IX_QD,
    IX_TH3, IX_TH3D, IX_W_DRIVE, IX_W_DRIVE_ABS, IX_W_FRICTION, NX,
};
use crate::snapshot::{Reader, SnapshotError, Writer};

/// Energy bookkeeping [J]: E(t) − E(0) = drive_work + hip_work − friction_loss − impact_loss.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ledger {
    /// ∫Q3 θ̇3 dt + Σ Λ3 θ̇3 (decorator drive).
    pub drive_work: f64,
    /// ∫|Q3 θ̇3| dt + Σ |Λ3 θ̇3|.
    pub drive_work_abs: f64,
    /// Σ P·v̄_hip of the hip impulses.
    pub hip_work: f64,
    /// Σ |ΔKE| of the hip impulses (what braking and pushing cost).
    pub hip_work_abs: f64,
    /// Energy dissipated by sliding friction.
    pub friction_loss: f64,
    /// Energy dissipated by plastic impacts.
    pub impact_loss: f64,
}

/// Energies of one environment [J].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    pub kinetic: f64,
    pub potential: f64,
    pub ledger: Ledger,
}

impl Energy {
    /// Total input work minus losses since the ledger was reset.
    pub fn net_input(&self) -> f64 {
        let l = &self.ledger;
        l.drive_work + l.hip_work - l.friction_loss - l.impact_loss
    }
}

/// Adds an event's impulsive energies to the ledger.
fn book(l: &mut Ledger, e: &Event) {
    l.drive_work += e.drive_work;
    l.drive_work_abs += e.drive_work.abs();
    l.hip_work += e.work_hip;
    if e.kind == EventKind::HipImpulse {
        l.hip_work_abs += (e.ke_plus - e.ke_minus).abs();
    }
    l.impact_loss += e.loss;
}

/// Status of a simulation: running or the failure that ended it.
pub type Status = Option<Failure>;

/// One walker with its state.
#[derive(Clone, Debug)]
pub struct WalkerSim {
    pub walker: Walker,
    pub z: HybridState<NX, Mode>,
    pub integrator: Integrator,
    pub settings: LoopSettings,
    /// Impulsive parts of the ledger (the continuous parts are quadratures in x).
    impulsive: Ledger,
    /// Total energy E = KE + V when the ledger was last reset [J].
    e0: f64,
    pub status: Status,
    /// Events since the last [`WalkerSim::clear_events`].
    pub events: Vec<Event>,
    /// ζ and the decorator source as the last advance left them: an advance that starts from
    /// exactly there needs no contact settling (nothing changed discontinuously).
    settled: Option<HybridState<NX, Mode>>,
    /// ... and the decorator source then (copied only when it changed: it is 26 words).
    settled_decorator: Decorator,
    /// The guard values there (valid while `settled` holds).
    memo: GuardMemo<GuardId, (ContactSolution, Angles)>,
}

impl WalkerSim {
    pub fn new(params: Params, opts: ModelOptions, method: Method) -> Self {
        let walker = Walker::new(params, opts);
        let mut sim = Self {
            walker,
            z: HybridState {
                t: 0.0,
                x: [0.0; NX],
                mode: Mode::new([Contact::Stick, Contact::Stick]),
            },
            integrator: Integrator::new(method),
            settings: LoopSettings::default(),
            impulsive: Ledger::default(),
            e0: 0.0,
            status: None,
            events: Vec::with_capacity(64),
            settled: None,
            settled_decorator: Decorator::default(),
            memo: GuardMemo::default(),
        };
        let q = Vector5::new(0.0, 0.0, 0.3, -0.3, 0.0);
        sim.set_state([Contact::Stick, Contact::Stick], &q, &Vector5::zeros(), 0.0);
        sim
    }

    /// Sets ζ: contact states, extended q and q̇ at time t. Feet declared on the ground are
    /// projected onto it (and pinned where they stick); the ledger restarts at zero.
    pub fn set_state(&mut self, feet: [Contact; 2], q: &Vector5<f64>, qd: &Vector5<f64>, t: f64) {
        let mut x = [0.0; NX];
        for i in 0..4 {
            x[i] = q[i];
            x[IX_QD + i] = qd[i];
        }
        x[IX_TH3] = q[4];
        x[IX_TH3D] = qd[4];
        let mut mode = Mode::new(feet);
        let (h_a, h_b, _, _) = self.walker.heights(&x);
        mode.armed = [
            h_a > self.walker.opts.arm_height,
            h_b > self.walker.opts.arm_height,
        ];
        let pts = crate::model::dynamics::points(&self.walker.params, &q_of(&x));
        let n = self.walker.ground.n;
        for (k, p) in [pts.foot_a, pts.foot_b].iter().enumerate() {
            mode.anchor[k] = p - n.dot(p) * n;
        }
        self.walker.project(&mode, t, &mut x);
        self.z = HybridState { t, x, mode };
        self.impulsive = Ledger::default();
        self.e0 = self.total_energy();
        self.status = None;
        self.integrator.restart();
        self.events.clear();
    }

    pub fn set_decorator(&mut self, d: Decorator) {
        self.walker.decorator = d;
        if let Some((th, thd)) = d.exact(self.z.t) {
            self.z.x[IX_TH3] = th;
            self.z.x[IX_TH3D] = thd;
        }
    }

    pub fn q(&self) -> Vector5<f64> {
        q_of(&self.z.x)
    }

    pub fn qd(&self) -> Vector5<f64> {
        qd_of(&self.z.x)
    }

    pub fn clear_events(&mut self) {
        self.events.clear();
    }

    /// Δ_imp: a hip impulse P (world frame) [N s] at the current time.
    pub fn apply_hip_impulse(&mut self, impulse: Vector2<f64>) {
        if self.status.is_some() || impulse == Vector2::zeros() {
            return;
        }
        let z = self.z;
        match self
            .walker
            .impulsive_event(&z.mode, z.t, &z.x, None, impulse)
        {
            Ok((x, mode, e)) => {
                book(&mut self.impulsive, &e);
                self.events.push(e);
                self.z.x = x;
                self.z.mode = mode;
                self.integrator.after_jump();
            }
            Err(b) => {
                let (f, e) = *b;
                self.events.push(e);
                self.status = Some(f);
            }
        }
    }

    /// Advances by `duration` seconds through every event (capped per call).
    pub fn advance(&mut self, duration: f64) -> Stop {
        self.advance_until(duration, |_| false)
    }

    /// Advances by at most `duration` seconds, stopping right after the first event for
    /// which `stop_after` is true (then returns [`Stop::Requested`]).
    pub fn advance_until(&mut self, duration: f64, stop_after: impl Fn(&Event) -> bool) -> Stop {
        if self.status.is_some() {
            return Stop::Terminal(self.status.map_or(0, |f| f as u8));
        }
        // An input may have changed discontinuously (a new decorator target or acceleration,
        // an impulse): the contact state must be consistent before integrating, else a force
        // that jumped negative would never cross its liftoff guard.
        // (Bit for bit: the state the last call left, which it checked finite, or a new one.)
        let settled = self.settled.as_ref().is_some_and(|z| {
            z.t == self.z.t && same_bits(&z.x, &self.z.x) && z.mode == self.z.mode
        }) && self.settled_decorator == self.walker.decorator;
        if !settled {
            // A non-finite state (set from outside, or left by an absurd impulse) is
            // `numerical`; the contact solve below would otherwise name it a Painlevé case. (A
            // settled state is the one the last advance checked at its end: a non-finite state
            // there ended the episode, so a non-finite state here is a new one.)
            if self.z.x.iter().any(|v| !v.is_finite()) {
                self.status = Some(Failure::Numerical);
                self.push_failure(Failure::Numerical);
                return Stop::Terminal(Failure::Numerical as u8);
            }
            self.memo.forget();
            self.integrator.invalidate();
            self.settle_contacts();
            if self.status.is_some() {
                return Stop::Terminal(self.status.map_or(0, |f| f as u8));
            }
        }
        let t_end = self.z.t + duration;
        let walker = &self.walker;
        let events = &mut self.events;
        let ledger = &mut self.impulsive;
        let stop = advance(
            walker,
            &mut self.z,
            t_end,
            &mut self.integrator,
            &self.settings,
            &mut self.memo,
            |e: Event| {
                book(ledger, &e);
                let stop = stop_after(&e);
                events.push(e);
                stop
            },
        );
        match stop {
            Stop::Reached | Stop::Requested => {}
            Stop::Terminal(code) => self.status = Failure::from_code(code),
            Stop::EventCap => {
                self.status = Some(Failure::EventCap);
                self.push_failure(Failure::EventCap);
            }
            Stop::Numerical(_) => {
                self.status = Some(Failure::Numerical);
                self.push_failure(Failure::Numerical);
            }
        }
        if self.status.is_none() && self.z.x.iter().any(|v| !v.is_finite()) {
            self.status = Some(Failure::Numerical);
            self.push_failure(Failure::Numerical);
        }
        // Debug builds check the physics every call: a violation ends the episode.
        if cfg!(debug_assertions) && self.status.is_none() && !self.physics_consistent() {
            self.status = Some(Failure::Numerical);
            self.push_failure(Failure::Numerical);
        }
        self.settled = Some(self.z);
        if self.settled_decorator != self.walker.decorator {
            self.settled_decorator = self.walker.decorator;
        }
        stop
    }

    /// Acceleration-level complementarity at the current state: switches the contact state if
    /// the current one is inconsistent (recorded as liftoff / slip events).
    pub fn settle_contacts(&mut self) {
        let z = self.z;
        if !z.mode.feet.iter().any(|c| c.on_ground()) {
            return;
        }
        let Some(feet) = self.walker.resolve_contacts(z.mode.feet, z.t, &z.x, None) else {
            self.status = Some(Failure::Painleve);
            self.push_failure(Failure::Painleve);
            return;
        };
        if feet == z.mode.feet {
            return;
        }
        let kind = if (0..2).any(|k| z.mode.feet[k].on_ground() && !feet[k].on_ground()) {
            EventKind::Liftoff
        } else if (0..2).any(|k| z.mode.feet[k] == Contact::Stick && feet[k] != Contact::Stick) {
            EventKind::SlipStart
        } else {
            EventKind::SlipStop
        };
        let ke = self.walker.kinetic(&z.x);
        let mut mode = z.mode;
        mode.feet = feet;
        for k in 0..2 {
            if !feet[k].on_ground() {
                mode.armed[k] = false;
            }
        }
        let pts = crate::model::dynamics::points(&self.walker.params, &self.q());
        let n = self.walker.ground.n;
        for (k, p) in [pts.foot_a, pts.foot_b].iter().enumerate() {
            if feet[k] == Contact::Stick && z.mode.feet[k] != Contact::Stick {
                mode.anchor[k] = p - n.dot(p) * n;
            }
        }
        let mut event = Event::continuous(
            kind,
            z.t,
            (0..2).find(|&k| feet[k] != z.mode.feet[k]),
            z.mode.feet,
            feet,
            ke,
        )
        .at(&self.walker, &z.x);
        event.impulse = self.contact_forces();
        self.events.push(event);
        self.z.mode = mode;
        self.integrator.after_jump();
        if !feet.iter().any(|c| c.on_ground()) {
            self.status = Some(Failure::Flight);
            self.push_failure(Failure::Flight);
        }
    }

    /// The physics guards of debug builds: the energy ledger closes (E − E0 = input − losses to
    /// 1e-5 of the energy scale) and every foot on the ground is pushed, not pulled, by it.
    pub fn physics_consistent(&self) -> bool {
        let e = self.energy();
        let p = &self.walker.params;
        let l = &e.ledger;
        let scale = self.e0.abs()
            + p.total_mass() * p.g * p.l()
            + l.drive_work_abs
            + l.hip_work_abs
            + l.friction_loss
            + l.impact_loss;
        let residual = (e.kinetic + e.potential - self.e0) - e.net_input();
        let forces = self.contact_forces();
        let pushed = (0..2).all(|k| {
            !self.z.mode.feet[k].on_ground() || forces[k][1] >= -1e-6 * p.total_mass() * p.g
        });
        residual.abs() <= 1e-5 * scale && pushed
    }

    fn push_failure(&mut self, f: Failure) {
        let ke = self.walker.kinetic(&self.z.x);
        let feet = self.z.mode.feet;
        self.events.push(
            Event::continuous(EventKind::Failure(f), self.z.t, None, feet, feet, ke)
                .at(&self.walker, &self.z.x),
        );
    }

    /// The energy ledger: impulsive sums plus the continuous quadratures.
    pub fn ledger(&self) -> Ledger {
        let x = &self.z.x;
        let mut ledger = self.impulsive;
        ledger.drive_work += x[IX_W_DRIVE];
        ledger.drive_work_abs += x[IX_W_DRIVE_ABS];
        ledger.friction_loss += x[IX_W_FRICTION];
        ledger
    }

    /// Writes the simulation's state (everything but the parameters, options and events).
    pub fn write_snapshot(&self, w: &mut Writer<'_>) {
        w.f64(self.z.t);
        for v in self.z.x {
            w.f64(v);
        }
        let m = &self.z.mode;
        for k in 0..2 {
            w.contact(m.feet[k]);
        }
        for k in 0..2 {
            w.word(u64::from(m.armed[k]));
        }
        for k in 0..2 {
            w.f64(m.anchor[k][0]);
            w.f64(m.anchor[k][1]);
        }
        for k in 0..2 {
            w.word(u64::from(m.violating[k]));
        }
        w.f64(self.integrator.proposed_step());
        let l = &self.impulsive;
        for v in [
            l.drive_work,
            l.drive_work_abs,
            l.hip_work,
            l.hip_work_abs,
            l.friction_loss,
            l.impact_loss,
        ] {
            w.f64(v);
        }
        w.f64(self.e0);
        w.status(self.status);
        w.decorator(&self.walker.decorator);
    }

    /// Restores what [`WalkerSim::write_snapshot`] wrote; events are cleared.
    pub fn read_snapshot(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        let t = r.f64();
        let mut x = [0.0; NX];
        for v in &mut x {
            *v = r.f64();
        }
        let mut mode = Mode::new([r.contact()?, r.contact()?]);
        for k in 0..2 {
            mode.armed[k] = r.word() != 0;
        }
        for k in 0..2 {
            mode.anchor[k] = r.vector2();
        }
        for k in 0..2 {
            mode.violating[k] = r.word() != 0;
        }
        let h = r.f64();
        let mut l = [0.0; 6];
        for v in &mut l {
            *v = r.f64();
        }
        let e0 = r.f64();
        let status = r.status()?;
        let decorator = r.decorator()?;
        if !(t.is_finite() && h.is_finite() && h > 0.0) {
            return Err(SnapshotError(format!("time {t} or step {h}")));
        }
        self.z = HybridState { t, x, mode };
        self.integrator.set_proposed_step(h);
        self.integrator.invalidate();
        self.impulsive = Ledger {
            drive_work: l[0],
            drive_work_abs: l[1],
            hip_work: l[2],
            hip_work_abs: l[3],
            friction_loss: l[4],
            impact_loss: l[5],
        };
        self.e0 = e0;
        self.status = status;
        self.walker.decorator = decorator;
        self.events.clear();
        Ok(())
    }

    /// E = KE + V [J].
    pub fn total_energy(&self) -> f64 {
        self.walker.kinetic(&self.z.x) + potential_energy(&self.walker.params, &self.q())
    }

    /// Total energy when the ledger was last reset [J].
    pub fn initial_energy(&self) -> f64 {
        self.e0
    }

    /// Kinetic, potential and the ledger.
    pub fn energy(&self) -> Energy {
        let x = &self.z.x;
        let ledger = self.ledger();
        Energy {
            kinetic: self.walker.kinetic(x),
            potential: potential_energy(&self.walker.params, &self.q()),
            ledger,
        }
    }

    /// Resets the energy ledger (continuous quadratures and impulsive sums) to zero.
    pub fn reset_ledger(&mut self) {
        self.impulsive = Ledger::default();
        self.e0 = self.total_energy();
        self.z.x[IX_W_DRIVE] = 0.0;
        self.z.x[IX_W_DRIVE_ABS] = 0.0;
        self.z.x[IX_W_FRICTION] = 0.0;
    }

    /// Hip position and velocity (world frame).
    pub fn hip(&self) -> (Vector2<f64>, Vector2<f64>) {
        let (s1, c1) = crate::model::trig::sin_cos(self.z.x[2]);
        self.hip_at(s1, c1)
    }

    /// The trigonometry of the current state's angles: the last advance's final flow
    /// evaluation computed it when the state is still the one that call left.
    pub fn state_angles(&self) -> Angles {
        let kept = |z: &HybridState<NX, Mode>| {
            [2, 3, IX_TH3]
                .iter()
                .all(|&i| z.x[i].to_bits() == self.z.x[i].to_bits())
        };
        match (self.memo.aux(), &self.settled) {
            (Some((_, ang)), Some(z)) if kept(z) => *ang,
            _ => angles(&self.z.x),
        }
    }

    /// [`WalkerSim::hip`] from sin θ1, cos θ1 of the current state (at hand: no trigonometry):
    /// hip = pA + l u(θ1), v_hip = v_A + l θ̇1 u'(θ1).
    pub fn hip_at(&self, s1: f64, c1: f64) -> (Vector2<f64>, Vector2<f64>) {
        let (x, l) = (&self.z.x, self.walker.params.l());
        let pos = Vector2::new(x[0] + l * s1, x[1] + l * c1);
        let vel = Vector2::new(x[4] + l * x[6] * c1, x[5] - l * x[6] * s1);
        (pos, vel)
    }

    /// Contact force (λ_t, λ_n) per foot at the current state (zero for feet off the ground).
    pub fn contact_forces(&self) -> [Vector2<f64>; 2] {
        self.walker
            .solve(self.z.mode.feet, self.z.t, &self.z.x)
            .map_or([Vector2::zeros(); 2], |(s, _)| s.lambda)
    }

    /// Current guard values (for diagnostics and tests).
    pub fn guard_values(&self) -> Vec<f64> {
        let g = self.walker.guards(&self.z.mode);
        let mut out = vec![0.0; g.len()];
        self.walker
            .guard_values(&self.z.mode, &g, self.z.t, &self.z.x, None, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::Params;
    use crate::model::walker::Gait;

    /// The guard values a control step starts from, kept from the last one (`memo`), are the
    /// values a fresh evaluation gives, bit for bit: the same runs with the memo forgotten
    /// before every step end in the same states, modes and events; the trigonometry kept
    /// with it is the state's.
    #[test]
    fn guard_memo_changes_no_bit() {
        let compass = ModelOptions {
            gait: Gait::Compass,
            ..ModelOptions::default()
        };
        let mut goswami = WalkerSim::new(Params::goswami(), compass, Method::default());
        // Near the passive gait's fixed point: it walks.
        let q = Vector5::new(0.0, 0.0, -0.2187, 0.3234, 0.0);
        let qd = Vector5::new(0.0, 0.0, 1.0918, 0.3772, 0.0);
        goswami.set_state([Contact::Stick, Contact::Off], &q, &qd, 0.0);
        let mut ladder = WalkerSim::new(
            Params::stepladder().without_decorator(),
            ModelOptions::default(),
            Method::default(),
        );
        let q = Vector5::new(0.0, 0.0, 0.26, -0.26, 0.0);
        ladder.set_state([Contact::Stick, Contact::Stick], &q, &Vector5::zeros(), 0.0);
        for (sim, dt, push) in [(goswami, 0.02, 0.0), (ladder, 0.05, 2.0)] {
            let (mut kept, mut fresh) = (sim.clone(), sim);
            let mut reused = 0;
            let mut angles_kept = 0;
            let mut events = 0;
            let mut steps = 0;
            for i in 0..250 {
                steps += 1;
                for (k, s) in [&mut kept, &mut fresh].into_iter().enumerate() {
                    if k == 1 {
                        s.memo.forget();
                    } else if s.memo.is_valid() {
                        reused += 1;
                    }
                    s.clear_events();
                    if push > 0.0 && i % 10 == 0 {
                        s.apply_hip_impulse(Vector2::new(push, 0.3));
                    }
                    s.advance(dt);
                }
                let bits = |s: &WalkerSim| s.z.x.map(f64::to_bits);
                assert_eq!(bits(&kept), bits(&fresh), "step {i}");
                // The trigonometry kept with the memo is the state's own.
                let trig = |a: Angles| (a.s.map(f64::to_bits), a.c.map(f64::to_bits));
                assert_eq!(
                    trig(kept.state_angles()),
                    trig(angles(&kept.z.x)),
                    "step {i}"
                );
                angles_kept += usize::from(kept.memo.aux().is_some());
                assert_eq!(kept.z.t.to_bits(), fresh.z.t.to_bits());
                assert!(kept.z.mode == fresh.z.mode && kept.status == fresh.status);
                assert_eq!(kept.events, fresh.events, "step {i}");
                events += kept.events.len();
                if kept.status.is_some() {
                    break;
                }
            }
            // Reused on every step that follows a plain one (not an impulse, not the first).
            assert!(
                reused * 10 >= steps * 8 && events >= 5,
                "reused {reused} of {steps}, events {events}"
            );
            // Single support ends its steps with the angles' trigonometry at hand; double
            // support at rest (skipped, no evaluation) and after a projection does not.
            if push == 0.0 {
                assert!(angles_kept * 10 >= steps * 9, "{angles_kept} of {steps}");
            }
            // A state moved from outside (z is public) is not mistaken for the memo's.
            kept.z.x[2] += 1e-3;
            let trig = |a: Angles| (a.s.map(f64::to_bits), a.c.map(f64::to_bits));
            assert_eq!(trig(kept.state_angles()), trig(angles(&kept.z.x)));
        }
    }
}
