use crate::error::{PomdpError, Result};
use crate::model::ExplicitPomdp;

/// RockSample(n, k) (Smith & Simmons 2004) in the layout of Trey Smith's ZMDP generators, which
/// wrote the published `RockSample_n_k.pomdp` files.
///
/// A robot on an `n × n` grid knows where `k` rocks lie but not which are good. States are
/// `(x, y, rocks)` numbered `(x·n + y)·2^k + bits`, rock 0 the most significant bit, then one
/// terminal state. Actions: `amn, ame, ams, amw` (north is `y + 1`), `ac0 … ac(k-1)` (check a rock),
/// `as` (sample). Leaving the grid eastwards pays 10 and ends; leaving it any other way, or sampling
/// where no rock lies, costs 100 and ends. Sampling a good rock pays 10 and makes it bad, a bad one
/// costs 10. A check reports the rock's true state with probability `(1 + 2^(-d/d0)) / 2`, `d` the
/// Euclidean distance and `d0` the half-efficiency distance; every other action observes `ogood`.
/// The robot starts at `(0, n / 2)` with every rock good or bad with probability 1/2.
#[derive(Debug, Clone, PartialEq)]
pub struct RockSample {
    /// The grid's side.
    pub n: usize,
    /// Rock positions `(x, y)`.
    pub rocks: Vec<(usize, usize)>,
    /// The half-efficiency distance `d0` of the sensor.
    pub half_efficiency_distance: f64,
    /// When set, check accuracies are rounded to this many decimals, as the published files print
    /// them (`%f`, six decimals).
    pub sensor_decimals: Option<i32>,
    /// The start cell.
    pub start: (usize, usize),
    /// γ.
    pub discount: f64,
    /// The end is an exit cell of its own that keeps the rocks, `(n² + 1)·2^k` states numbered
    /// `(cell·2^k + bits)` with the exit as cell `n²`, as APPL's POMDPX files lay RockSample out;
    /// otherwise (the published `.pomdp` files) one terminal state, `n²·2^k + 1` states. The two
    /// are the same problem. [`RockSample::factors`] splits the former into the robot's cell and
    /// the rocks.
    pub exit_keeps_rocks: bool,
}

/// A published instance: `(n, k, rocks, d0)`.
type Instance = (usize, usize, &'static [(usize, usize)], f64);

/// The instances published with ZMDP, and APPL's 11,11: `(n, k, rocks, d0)`. ZMDP's 4×4
/// generator uses `e^-d`, i.e. `d0 = ln 2`; its 5×5 one `d0 = 4`; the larger ones `d0 = 20`.
const PUBLISHED: &[Instance] = &[
    (
        4,
        4,
        &[(3, 1), (2, 1), (1, 3), (1, 0)],
        std::f64::consts::LN_2,
    ),
    (5, 5, &[(2, 4), (0, 4), (3, 3), (2, 2), (4, 1)], 4.0),
    (
        5,
        7,
        &[(1, 0), (2, 1), (1, 2), (2, 2), (4, 2), (0, 3), (3, 4)],
        20.0,
    ),
    (
        7,
        8,
        &[
            (2, 0),
            (0, 1),
            (3, 1),
            (6, 3),
            (2, 4),
            (3, 4),
            (5, 5),
            (1, 6),
        ],
        20.0,
    ),
    // as APPL's RockSample_11_11.pomdpx lays it out (its description names the rocks)
    (
        11,
        11,
        &[
            (0, 3),
            (0, 7),
            (1, 8),
            (2, 4),
            (3, 3),
            (3, 8),
            (4, 3),
            (5, 8),
            (6, 1),
            (9, 3),
            (9, 9),
        ],
        20.0,
    ),
];

/// The largest number of rocks (the state count grows as `n²·2^k`).
pub const MAX_ROCKS: usize = 16;

impl RockSample {
    /// RockSample(n, k): the published instance where there is one (4,4; 5,5; 5,7; 7,8; 11,11),
    /// otherwise rocks placed by a fixed pseudo-random draw (the same every time) with `d0 = 20`.
    pub fn new(n: usize, k: usize) -> Result<Self> {
        if !(1..=64).contains(&n) {
            return Err(PomdpError::invalid(
                "RockSample n",
                format!("{n} is not in 1..=64"),
            ));
        }
        if k > MAX_ROCKS || k > n * n - 1 {
            return Err(PomdpError::invalid(
                "RockSample k",
                format!(
                    "{k} rocks do not fit (at most {} and fewer than the {} cells)",
                    MAX_ROCKS,
                    n * n
                ),
            ));
        }
        let start = (0, n / 2);
        if let Some(&(_, _, rocks, d0)) = PUBLISHED.iter().find(|p| p.0 == n && p.1 == k) {
            return Ok(RockSample {
                n,
                rocks: rocks.to_vec(),
                half_efficiency_distance: d0,
                sensor_decimals: Some(6),
                start,
                discount: 0.95,
                exit_keeps_rocks: false,
            });
        }
        // SplitMix64 with a fixed seed: distinct cells, never the start cell
        let mut state: u64 = 0x5EED_0000 ^ ((n as u64) << 8) ^ k as u64;
        let mut next = || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        let mut rocks = Vec::with_capacity(k);
        while rocks.len() < k {
            let c = (next() % (n * n) as u64) as usize;
            let p = (c / n, c % n);
            if p != start && !rocks.contains(&p) {
                rocks.push(p);
            }
        }
        Ok(RockSample {
            n,
            rocks,
            half_efficiency_distance: 20.0,
            sensor_decimals: Some(6),
            start,
            discount: 0.95,
            exit_keeps_rocks: false,
        })
    }

    /// With [`RockSample::exit_keeps_rocks`], the split of its states into the robot's cell
    /// (`n² + 1` values, observed) and one variable per rock (hidden), rock 0 first: the
    /// variables of APPL's `RockSample_n_k.pomdpx`. `None` for the one-terminal layout, whose
    /// states are not a product.
    pub fn factors(&self) -> Option<crate::factors::StateFactors> {
        if !self.exit_keeps_rocks {
            return None;
        }
        let sizes = std::iter::once(self.n * self.n + 1)
            .chain(std::iter::repeat_n(2, self.k()))
            .collect();
        let observed = std::iter::once(true)
            .chain(std::iter::repeat_n(false, self.k()))
            .collect();
        crate::factors::StateFactors::new(sizes, observed).ok()
    }

    fn k(&self) -> usize {
        self.rocks.len()
    }

    /// The first end state (the only one without [`RockSample::exit_keeps_rocks`]).
    fn terminal(&self) -> usize {
        (self.n * self.n) << self.k()
    }

    fn is_end(&self, s: usize) -> bool {
        s >= self.terminal()
    }

    /// The end state reached from `bits`.
    fn end_of(&self, bits: usize) -> usize {
        if self.exit_keeps_rocks {
            self.terminal() | bits
        } else {
            self.terminal()
        }
    }

    fn decode(&self, s: usize) -> (usize, usize, usize) {
        let bits = s & ((1 << self.k()) - 1);
        let cell = s >> self.k();
        (cell / self.n, cell % self.n, bits)
    }

    fn encode(&self, x: usize, y: usize, bits: usize) -> usize {
        ((x * self.n + y) << self.k()) | bits
    }

    fn good(&self, bits: usize, i: usize) -> bool {
        bits >> (self.k() - 1 - i) & 1 == 1
    }

    /// The probability that checking rock `i` from `(x, y)` reports its true state.
    pub fn sensor_accuracy(&self, x: usize, y: usize, i: usize) -> f64 {
        let (rx, ry) = self.rocks[i];
        let d = ((x as f64 - rx as f64).powi(2) + (y as f64 - ry as f64).powi(2)).sqrt();
        let e = 0.5 * (1.0 + (-d / self.half_efficiency_distance).exp2());
        match self.sensor_decimals {
            Some(dp) => {
                let scale = 10f64.powi(dp);
                (e * scale).round() / scale
            }
            None => e,
        }
    }

    /// What action `a` does from a non-terminal state: (next state, reward).
    fn outcome(&self, s: usize, a: usize) -> (usize, f64) {
        let (x, y, bits) = self.decode(s);
        let (n, k, end) = (self.n, self.k(), self.end_of(bits));
        match a {
            0 if y + 1 < n => (self.encode(x, y + 1, bits), 0.0),
            1 if x + 1 < n => (self.encode(x + 1, y, bits), 0.0),
            1 => (end, 10.0),
            2 if y > 0 => (self.encode(x, y - 1, bits), 0.0),
            3 if x > 0 => (self.encode(x - 1, y, bits), 0.0),
            0 | 2 | 3 => (end, -100.0),
            a if a < 4 + k => (s, 0.0),
            _ => match self.rocks.iter().position(|&r| r == (x, y)) {
                Some(i) => {
                    let r = if self.good(bits, i) { 10.0 } else { -10.0 };
                    (self.encode(x, y, bits & !(1 << (k - 1 - i))), r)
                }
                None => (end, -100.0),
            },
        }
    }
}

impl ExplicitPomdp for RockSample {
    fn n_states(&self) -> usize {
        if self.exit_keeps_rocks {
            (self.n * self.n + 1) << self.k()
        } else {
            self.terminal() + 1
        }
    }
    fn n_actions(&self) -> usize {
        5 + self.k()
    }
    fn n_observations(&self) -> usize {
        2
    }
    fn discount(&self) -> f64 {
        self.discount
    }
    fn transition(&self, s: usize, a: usize) -> Vec<(usize, f64)> {
        if self.is_end(s) {
            return vec![(s, 1.0)];
        }
        vec![(self.outcome(s, a).0, 1.0)]
    }
    fn observation(&self, a: usize, s2: usize) -> Vec<(usize, f64)> {
        if self.is_end(s2) || a < 4 || a >= 4 + self.k() {
            return vec![(0, 1.0)];
        }
        let i = a - 4;
        let (x, y, bits) = self.decode(s2);
        let acc = self.sensor_accuracy(x, y, i);
        let (good, bad) = if self.good(bits, i) {
            (acc, 1.0 - acc)
        } else {
            (1.0 - acc, acc)
        };
        vec![(0, good), (1, bad)]
    }
    fn reward(&self, s: usize, a: usize, _s2: usize, _o: usize) -> f64 {
        if self.is_end(s) {
            0.0
        } else {
            self.outcome(s, a).1
        }
    }
    fn reward_depends_on_outcome(&self) -> bool {
        false
    }
    fn initial_belief(&self) -> Vec<(usize, f64)> {
        let k = self.k();
        let p = 1.0 / (1u64 << k) as f64;
        (0..1usize << k)
            .map(|b| (self.encode(self.start.0, self.start.1, b), p))
            .collect()
    }
    fn state_name(&self, s: usize) -> Option<String> {
        let (x, y, bits) = self.decode(s);
        if self.is_end(s) {
            return Some(if self.exit_keeps_rocks {
                let rocks: String = (0..self.k())
                    .map(|i| if self.good(bits, i) { '1' } else { '0' })
                    .collect();
                format!("st{rocks}")
            } else {
                "st".into()
            });
        }
        let rocks: String = (0..self.k())
            .map(|i| if self.good(bits, i) { '1' } else { '0' })
            .collect();
        Some(if self.n <= 10 {
            format!("s{x}{y}{rocks}")
        } else {
            format!("s{x}_{y}_{rocks}")
        })
    }
    fn action_name(&self, a: usize) -> Option<String> {
        let k = self.k();
        Some(match a {
            0 => "amn".into(),
            1 => "ame".into(),
            2 => "ams".into(),
            3 => "amw".into(),
            a if a < 4 + k => format!("ac{}", a - 4),
            _ => "as".into(),
        })
    }
    fn observation_name(&self, o: usize) -> Option<String> {
        Some(["ogood", "obad"][o].into())
    }
}
