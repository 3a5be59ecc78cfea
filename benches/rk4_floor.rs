//! The cost floor of issue 2: a hand-written fixed-step RK4 loop over the walker's
//! single-support equations (the same `accelerations` the simulator's flow calls), h = 0.01 s
//! (the RK4 step that meets 1e-6 in state and 1e-7 s in event times, `benchmarks/`), two steps
//! per 0.02 s control step, no events and no bookkeeping. Shared by `benches/batch.rs` and
//! `examples/floor_ratio.rs`.

use nalgebra::Vector5;
use stepladder_env::model::contact::{accelerations, Contact};
use stepladder_env::model::dynamics::{DecoratorMount, Ground};
use stepladder_env::model::params::Params;
use stepladder_env::model::trig::Angles;

/// (θ1, θ2, θ̇1, θ̇2) near the Goswami gait's fixed point, standing on A.
pub const START: [f64; 4] = [-0.2187, 0.3234, 1.0918, 0.3772];

/// The floor's state and equations.
pub struct Rk4Floor {
    p: Params,
    ground: Ground,
}

impl Rk4Floor {
    pub fn goswami() -> Self {
        let p = Params::goswami();
        Self {
            ground: Ground::new(p.slope),
            p,
        }
    }

    fn f(&self, x: &[f64; 4]) -> [f64; 4] {
        let ang = Angles::new(x[0], x[1], 0.0);
        let qd = Vector5::new(0.0, 0.0, x[2], x[3], 0.0);
        let feet = [Contact::Stick, Contact::Off];
        let (s, _) = accelerations(
            &self.p,
            &self.ground,
            &ang,
            &qd,
            0.0,
            feet,
            DecoratorMount::Hip,
        )
        .expect("single support is regular");
        [x[2], x[3], s.qdd_f[2], s.qdd_f[3]]
    }

    /// One 0.02 s control step of one env: two RK4 steps of 0.01 s; an env that has fallen
    /// past θ1 = 0.3 starts again (the floor never switches legs).
    #[inline]
    pub fn control_step(&self, x: &mut [f64; 4]) {
        let h = 0.01;
        for _ in 0..2 {
            let k1 = self.f(x);
            let y2: [f64; 4] = std::array::from_fn(|i| x[i] + 0.5 * h * k1[i]);
            let k2 = self.f(&y2);
            let y3: [f64; 4] = std::array::from_fn(|i| x[i] + 0.5 * h * k2[i]);
            let k3 = self.f(&y3);
            let y4: [f64; 4] = std::array::from_fn(|i| x[i] + h * k3[i]);
            let k4 = self.f(&y4);
            *x = std::array::from_fn(|i| {
                x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
        }
        if x[0] > 0.3 {
            *x = START;
        }
    }
}
