//! Has the target moved from where it stopped? The test behind a new heading of motion.
//!
//! A hovering target's velocity estimate is noise, and at the shipped hold speed its planar
//! speed is above ε_v in about a third of the frames (σ_v ≈ 0.035 m/s per axis at hover), each
//! of which makes the noise's direction the heading of motion (3.2.13). A target that sets off
//! moves away from where it stopped, which noise does not. So the target is either *stopped*
//! or *moving*, judged on the position estimate against an anchor `p̄`, the mean of the fixes
//! since the anchor was set, at the χ² quantile `chi2` (2 degrees of freedom):
//!
//! ```text
//! far(p) = (p − p̄)ᵀ (2P)⁻¹ (p − p̄) > χ²
//! ```
//!
//! - stopped: every fix joins the anchor; a fix above the hold speed that is far from it
//!   starts moving (and a new anchor at that fix);
//! - moving: a far fix restarts the anchor there, a near one joins it; once the anchor has
//!   held for [`STOP_AFTER_S`], the target is stopped (at that anchor).
//!
//! Only a moving fix above the hold speed gives a heading. The fix that sets off
//! ([`MotionTest::set_off`]) is where the projection restarts its heading filter: the held
//! heading of a stopped target is no measurement of the way it leaves, and low-passing from it
//! would only delay the new heading by the filter's lag. `P` is the filter's position
//! covariance now; the mean's own covariance is taken as `P` too, since the filter's estimates
//! are correlated in time and `P/n` would overstate how well the mean is known.

use nalgebra::{Matrix2, Vector2};

/// A planar position estimate with its covariance (m, m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarFix {
    pub p_m: Vector2<f64>,
    pub cov_m2: Matrix2<f64>,
}

/// A moving target whose position stays near one anchor this long is stopped \[s\]: at the
/// default noise the anchor's radius is about 1.5 cm, so a target slower than ~3 cm/s stops.
pub const STOP_AFTER_S: f64 = 0.5;

#[derive(Debug, Clone, Copy)]
struct Anchor {
    sum_m: Vector2<f64>,
    count: u32,
    since_s: f64,
}

impl Anchor {
    fn at(t_s: f64, fix: &PlanarFix) -> Self {
        Self {
            sum_m: fix.p_m,
            count: 1,
            since_s: t_s,
        }
    }

    fn join(&mut self, fix: &PlanarFix) {
        self.sum_m += fix.p_m;
        self.count += 1;
    }

    /// `(p − p̄)ᵀ (2P)⁻¹ (p − p̄)`; a `P` that is not positive definite counts as far.
    fn distance(&self, fix: &PlanarFix) -> f64 {
        let d = fix.p_m - self.sum_m / f64::from(self.count);
        match (fix.cov_m2 * 2.0).cholesky() {
            Some(c) => d.dot(&c.solve(&d)),
            None => f64::INFINITY,
        }
    }
}

/// Stopped or moving, with the anchor (module docs); `chi2 = 0` turns it off.
#[derive(Debug, Clone)]
pub struct MotionTest {
    chi2: f64,
    anchor: Option<Anchor>,
    moving: bool,
    set_off: bool,
}

impl MotionTest {
    pub fn new(chi2: f64) -> Self {
        Self {
            chi2,
            anchor: None,
            moving: false,
            set_off: false,
        }
    }

    pub fn reset(&mut self) {
        self.anchor = None;
        self.moving = false;
        self.set_off = false;
    }

    /// Whether the fix at `t_s` gives a heading of motion, given whether the target's speed is
    /// above the hold speed (`fast`). Off, that is `fast` alone.
    pub fn heading_from(&mut self, t_s: f64, fix: PlanarFix, fast: bool) -> bool {
        self.set_off = false;
        if self.chi2 <= 0.0 {
            return fast;
        }
        let Some(a) = self.anchor.as_mut() else {
            self.anchor = Some(Anchor::at(t_s, &fix));
            return false;
        };
        let far = a.distance(&fix) > self.chi2;
        if self.moving {
            if far {
                *a = Anchor::at(t_s, &fix);
            } else {
                a.join(&fix);
                self.moving = t_s - a.since_s < STOP_AFTER_S;
            }
        } else if far && fast {
            self.moving = true;
            self.set_off = true;
            *a = Anchor::at(t_s, &fix);
        } else {
            a.join(&fix);
        }
        self.moving && fast
    }

    /// Whether the last [`Self::heading_from`] was the fix where a stopped target set off
    /// (never when off).
    pub fn set_off(&self) -> bool {
        self.set_off
    }
}
