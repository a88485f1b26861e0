//! Generators of the classic benchmark models. Each is an [`ExplicitPomdp`](crate::ExplicitPomdp)
//! that converts into a [`TabularPomdp`] equal to the published file.

mod lasertag;
pub mod random;
mod rocksample;
mod tag;
mod tiger;

pub use lasertag::{LaserTag, LaserTagUpdater};
pub use rocksample::RockSample;
pub use tag::Tag;
pub use tiger::Tiger;

use crate::{Result, TabularPomdp};

/// The models `barkeep gen` knows, by name: `tiger`, `tag`, `rocksample N K`, and the mixed
/// observability twins `tag_momdp` and `rocksample_N_K_momdp`.
#[derive(Debug, Clone, PartialEq)]
pub enum Builtin {
    /// Tiger (Kaelbling, Littman & Cassandra 1998).
    Tiger,
    /// Tag (Pineau, Gordon & Thrun 2003), as APPL's `TagAvoid.pomdp`.
    Tag,
    /// RockSample(n, k) (Smith & Simmons 2004), as the published `.pomdp` files.
    RockSample(usize, usize),
    /// Tag with the robot's cell fully observed, as APPL's `TagAvoid.pomdpx`: 870 states as
    /// [`Builtin::Tag`], 58 observations (the robot's cell with its reading or `yes`), and the
    /// states declared as robot (29, observed) × target (30, hidden). Two departures from
    /// [`Builtin::Tag`], both APPL's: the target follows the movement rule everywhere (`Tag {
    /// appl_quirks: false }`: the POMDPX file has none of the flat file's four departures), and in
    /// Tag a `yes` before the robot's first reading leaves its cell unknown.
    TagMomdp,
    /// RockSample(n, k) with the robot's cell fully observed, as APPL's `RockSample_n_k.pomdpx`:
    /// the exit keeps the rocks ([`RockSample::exit_keeps_rocks`], `(n² + 1)·2^k` states), the
    /// observation is the robot's cell with the sensor's reading, and the states are declared as
    /// the cell (observed) and one variable per rock (hidden). The same problem as
    /// [`Builtin::RockSample`], in which the cell is known anyway.
    RockSampleMomdp(usize, usize),
}

impl Builtin {
    /// Builds the model.
    pub fn build(&self) -> Result<TabularPomdp> {
        match *self {
            Builtin::Tiger => TabularPomdp::from_explicit(&Tiger::default()),
            Builtin::Tag => TabularPomdp::from_explicit(&Tag::default()),
            Builtin::RockSample(n, k) => TabularPomdp::from_explicit(&RockSample::new(n, k)?),
            Builtin::TagMomdp => {
                let f = crate::factors::StateFactors::new(vec![29, 30], vec![true, false])?;
                TabularPomdp::from_explicit(&Tag { appl_quirks: false })?.with_observed_part(f)
            }
            Builtin::RockSampleMomdp(n, k) => {
                let rs = RockSample {
                    exit_keeps_rocks: true,
                    ..RockSample::new(n, k)?
                };
                let f = rs.factors().ok_or_else(|| {
                    crate::PomdpError::invalid("RockSample", "its states do not factor")
                })?;
                TabularPomdp::from_explicit(&rs)?.with_observed_part(f)
            }
        }
    }

    /// About the bytes building the model takes at its peak, from its sizes alone, before
    /// anything is built; `None` when the instance is refused anyway (see [`RockSample::new`]).
    /// Per `(s, a)` row 48 bytes (four row offsets and a reward), per table entry 28 (a column and
    /// a probability, stored and transposed), per state 64; a twin twice that, since it is made
    /// from the flat tables. Measured on RockSample 11,11: 446 MB peak for the flat model (this
    /// says 504 MB), 849 MB for the twin (1 008 MB).
    pub fn estimated_bytes(&self) -> Option<u128> {
        let (states, actions, entries, copies): (u128, u128, u128, u128) = match *self {
            Builtin::Tiger => (2, 3, 12, 1),
            Builtin::Tag => (870, 5, 870 * 5 * 8, 1),
            Builtin::TagMomdp => (870, 5, 870 * 5 * 8, 2),
            Builtin::RockSample(n, k) | Builtin::RockSampleMomdp(n, k) => {
                let k = RockSample::new(n, k).ok()?.rocks.len() as u128;
                let (n, twin) = (n as u128, matches!(self, Builtin::RockSampleMomdp(..)));
                let cells = if twin { n * n + 1 } else { n * n };
                let (states, actions) = (cells << k, k + 5);
                // one successor per (s, a); one reading per (s', a), two after a check
                let entries = states * actions + states * (actions + k);
                (states, actions, entries, if twin { 2 } else { 1 })
            }
        };
        Some(copies * (states * actions * 48 + entries * 28 + states * 64))
    }

    /// Parses a name such as `tiger`, `tag`, `rocksample_7_8` or `rocksample-4-4`, and
    /// `tag_momdp` or `rocksample_7_8_momdp` for the mixed observability twins.
    pub fn from_name(name: &str) -> Option<Builtin> {
        let lower = name.to_ascii_lowercase();
        match lower.as_str() {
            "tiger" => return Some(Builtin::Tiger),
            "tag" | "tagavoid" => return Some(Builtin::Tag),
            "tag_momdp" | "tag-momdp" | "tagavoid_momdp" | "tagavoid-momdp" => {
                return Some(Builtin::TagMomdp)
            }
            _ => {}
        }
        let rest = lower.strip_prefix("rocksample")?;
        let mut it = rest.split(['_', '-', ':', ',']).filter(|p| !p.is_empty());
        let n = it.next()?.parse().ok()?;
        let k = it.next()?.parse().ok()?;
        match it.next() {
            None => Some(Builtin::RockSample(n, k)),
            Some("momdp") => it
                .next()
                .is_none()
                .then_some(Builtin::RockSampleMomdp(n, k)),
            Some(_) => None,
        }
    }
}

/// Tag's rule for the target (shared by [`Tag`] and [`LaserTag`]): from cell `target` at `t`,
/// with the robot at `r` (both as (x, y)), it stays with 0.2 and for each axis steps away with
/// 0.4 (0.2 each way when level with the robot on that axis); `moved(d)` is the cell a step `d`
/// leads to (the same cell when blocked). Equal cells are merged, in the order first reached.
fn flee(
    r: (i32, i32),
    t: (i32, i32),
    target: usize,
    moved: impl Fn((i32, i32)) -> usize,
) -> Vec<(usize, f64)> {
    let mut out = vec![(target, 0.2)];
    let mut axis = |away: &[(i32, i32)]| {
        let p = 0.4 / away.len() as f64;
        for &d in away {
            let t2 = moved(d);
            match out.iter_mut().find(|e| e.0 == t2) {
                Some(e) => e.1 += p,
                None => out.push((t2, p)),
            }
        }
    };
    match t.0.cmp(&r.0) {
        std::cmp::Ordering::Greater => axis(&[(1, 0)]),
        std::cmp::Ordering::Less => axis(&[(-1, 0)]),
        std::cmp::Ordering::Equal => axis(&[(1, 0), (-1, 0)]),
    }
    match t.1.cmp(&r.1) {
        std::cmp::Ordering::Greater => axis(&[(0, 1)]),
        std::cmp::Ordering::Less => axis(&[(0, -1)]),
        std::cmp::Ordering::Equal => axis(&[(0, 1), (0, -1)]),
    }
    out
}
