//! Bit-exact snapshots of an environment: every word of its state (hybrid state ζ, integrator
//! step proposal, energy ledger, status, decorator source, RNG, task counters) as u64 words,
//! so that a restored env continues bit-for-bit. f64 values travel as their IEEE bits.

use nalgebra::Vector2;

use crate::model::contact::Contact;
use crate::model::decorator::{Decorator, FourierMotion, MAX_HARMONICS};
use crate::model::walker::{Failure, NX};

/// Words of one snapshot.
pub const SNAPSHOT_WORDS: usize = 1 // version
    + 1 + NX // t, x
    + 2 + 2 + 4 + 2 // feet, armed, anchors, violating
    + 1 // integrator step proposal
    + 6 // impulsive ledger
    + 1 // E0
    + 1 // status
    + 1 + DECORATOR_SLOTS // decorator kind and slots
    + 4 // RNG
    + 4; // task counters
/// A decorator source's words: a Fourier motion (offset, n, amplitudes, frequencies, phases,
/// ramp) and, for the residual source, its target and bandwidth.
const DECORATOR_SLOTS: usize = 5 + 3 * MAX_HARMONICS;
/// Format version, the first word.
pub const SNAPSHOT_VERSION: u64 = 3;

/// Why a snapshot cannot be restored.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SnapshotError(pub String);

impl std::fmt::Display for SnapshotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "invalid snapshot: {}", self.0)
    }
}

impl std::error::Error for SnapshotError {}

/// Sequential writer of words.
pub struct Writer<'a> {
    out: &'a mut [u64],
    at: usize,
}

impl<'a> Writer<'a> {
    pub fn new(out: &'a mut [u64]) -> Self {
        Self { out, at: 0 }
    }
    pub fn word(&mut self, w: u64) {
        self.out[self.at] = w;
        self.at += 1;
    }
    pub fn f64(&mut self, v: f64) {
        self.word(v.to_bits());
    }
    pub fn contact(&mut self, c: Contact) {
        self.word(u64::from(c.code()));
    }
    pub fn status(&mut self, s: Option<Failure>) {
        self.word(s.map_or(0, |f| f as u64));
    }
    pub fn decorator(&mut self, d: &Decorator) {
        let mut slots = [0.0; DECORATOR_SLOTS];
        let fourier = |slots: &mut [f64; DECORATOR_SLOTS], m: &FourierMotion| {
            let h = MAX_HARMONICS;
            slots[0] = m.offset;
            slots[1] = m.n as f64;
            slots[2..2 + h].copy_from_slice(&m.amp);
            slots[2 + h..2 + 2 * h].copy_from_slice(&m.omega);
            slots[2 + 2 * h..2 + 3 * h].copy_from_slice(&m.phase);
            slots[2 + 3 * h] = m.ramp;
        };
        let kind = match d {
            Decorator::Fourier(m) => {
                fourier(&mut slots, m);
                0
            }
            Decorator::Track { target, omega } => {
                slots[0] = *target;
                slots[1] = *omega;
                1
            }
            Decorator::Accel { value } => {
                slots[0] = *value;
                2
            }
            Decorator::Residual {
                base,
                target,
                omega,
            } => {
                fourier(&mut slots, base);
                slots[3 + 3 * MAX_HARMONICS] = *target;
                slots[4 + 3 * MAX_HARMONICS] = *omega;
                3
            }
        };
        self.word(kind);
        for v in slots {
            self.f64(v);
        }
    }
    pub fn written(&self) -> usize {
        self.at
    }
}

/// Sequential reader of words.
pub struct Reader<'a> {
    data: &'a [u64],
    at: usize,
}

impl<'a> Reader<'a> {
    pub fn new(data: &'a [u64]) -> Self {
        Self { data, at: 0 }
    }
    pub fn word(&mut self) -> u64 {
        let w = self.data[self.at];
        self.at += 1;
        w
    }
    pub fn f64(&mut self) -> f64 {
        f64::from_bits(self.word())
    }
    pub fn contact(&mut self) -> Result<Contact, SnapshotError> {
        let w = self.word();
        u8::try_from(w)
            .ok()
            .and_then(Contact::from_code)
            .ok_or_else(|| SnapshotError(format!("contact code {w}")))
    }
    pub fn status(&mut self) -> Result<Option<Failure>, SnapshotError> {
        match self.word() {
            0 => Ok(None),
            w => u8::try_from(w)
                .ok()
                .and_then(Failure::from_code)
                .map(Some)
                .ok_or_else(|| SnapshotError(format!("status code {w}"))),
        }
    }
    pub fn vector2(&mut self) -> Vector2<f64> {
        let x = self.f64();
        Vector2::new(x, self.f64())
    }
    pub fn decorator(&mut self) -> Result<Decorator, SnapshotError> {
        let kind = self.word();
        let mut slots = [0.0; DECORATOR_SLOTS];
        for v in &mut slots {
            *v = self.f64();
        }
        let fourier = |slots: &[f64; DECORATOR_SLOTS]| {
            let n = slots[1] as usize;
            if n > MAX_HARMONICS {
                return Err(SnapshotError(format!("{n} harmonics")));
            }
            let h = MAX_HARMONICS;
            let mut m = FourierMotion::new(
                slots[0],
                &slots[2..2 + n],
                &slots[2 + h..2 + h + n],
                &slots[2 + 2 * h..2 + 2 * h + n],
            );
            m.ramp = slots[2 + 3 * h];
            Ok(m)
        };
        match kind {
            0 => Ok(Decorator::Fourier(fourier(&slots)?)),
            1 => Ok(Decorator::Track {
                target: slots[0],
                omega: slots[1],
            }),
            2 => Ok(Decorator::Accel { value: slots[0] }),
            3 => Ok(Decorator::Residual {
                base: fourier(&slots)?,
                target: slots[3 + 3 * MAX_HARMONICS],
                omega: slots[4 + 3 * MAX_HARMONICS],
            }),
            k => Err(SnapshotError(format!("decorator kind {k}"))),
        }
    }
}
