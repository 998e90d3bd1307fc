//! The state-variable filter (SVF) of the regression: `F(s) = w^5 / (s + w)^5`.
//!
//! For a signal `v` it returns `F v`, `s F v` and `s^2 F v` (the filtered signal and its first
//! two derivatives, exactly, as states of one filter), so that a linear ODE
//! `M s'' + D s' = f` holds for the filtered signals with the same parameters:
//! `M (s^2 F s) + D (s F s) = F f` (the filter commutes with a linear time-invariant system;
//! no derivative of the noisy measurement is ever taken). The filter runs in continuous time
//! with each interval's own length, so irregular time stamps need no resampling: a voltage is
//! held over its interval (zero-order hold, as the motors saw it), a measured position is
//! interpolated linearly between its samples.
//!
//! Linear interpolation attenuates a sampled signal by `sinc^2(w h / 2)`, which is
//! `1 + (s h)^2 / 12 + (s h)^4 / 360 + ...` for a sample interval `h`: on the paper's robot
//! (pole 44 1/s, h = 10 ms) it biased the inertia estimates by about 1 %. The filter's order 5
//! gives `s^3 F` and `s^4 F` as well, and the outputs for a [`Hold::Linear`] signal are
//! corrected by the inverse series (and likewise for `s F` and `s^2 F`), with `h` the interval
//! ending at the row:
//!
//! ```text
//! F v = F v_lin - (h^2 / 12) s^2 F v_lin + (h^4 / 240) s^4 F v_lin
//! ```

/// How a sampled signal is continued between samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hold {
    /// Sample k holds from `t_k` to `t_k+1` (a voltage under zero-order hold).
    Zero,
    /// Linear between samples (a measured position).
    Linear,
}

/// The filter `w^5 / (s + w)^5` of bandwidth `w` (rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Svf {
    /// rad/s, > 0.
    pub bandwidth: f64,
}

impl Svf {
    /// The time after which the response to the filter's initial state has decayed below
    /// about 1e-3 of its start: `16 / w` s (`(w t)^4 / 24 e^(-w t)` = 3e-4 there).
    pub fn settling_time(&self) -> f64 {
        16.0 / self.bandwidth
    }

    /// `[F v, s F v, s^2 F v]` at every `t_k`, starting from the steady state of `v[0]`.
    pub fn apply(&self, t: &[f64], v: &[f64], hold: Hold) -> Vec<[f64; 3]> {
        let w = self.bandwidth;
        // (s + w)^5 = s^5 + 5 w s^4 + 10 w^2 s^3 + 10 w^3 s^2 + 5 w^4 s + w^5.
        let c = [
            w.powi(5),
            5.0 * w.powi(4),
            10.0 * w.powi(3),
            10.0 * w * w,
            5.0 * w,
        ];
        let f = |z: &[f64; 5], input: f64| -> [f64; 5] {
            let top = c[0] * (input - z[0]) - c[1] * z[1] - c[2] * z[2] - c[3] * z[3] - c[4] * z[4];
            [z[1], z[2], z[3], z[4], top]
        };
        let mut z = [v.first().copied().unwrap_or(0.0), 0.0, 0.0, 0.0, 0.0];
        let mut out = Vec::with_capacity(t.len());
        for k in 0..t.len() {
            let h = if k > 0 {
                t[k] - t[k - 1]
            } else {
                t.get(1).map_or(0.0, |t1| t1 - t[0])
            };
            out.push(match hold {
                Hold::Zero => [z[0], z[1], z[2]],
                Hold::Linear => {
                    let (a, b) = (h * h / 12.0, h.powi(4) / 240.0);
                    [z[0] - a * z[2] + b * z[4], z[1] - a * z[3], z[2] - a * z[4]]
                }
            });
            if k + 1 == t.len() {
                break;
            }
            let dt = t[k + 1] - t[k];
            let (a, b) = match hold {
                Hold::Zero => (v[k], v[k]),
                Hold::Linear => (v[k], v[k + 1]),
            };
            let at = |tau: f64| a + (b - a) * tau / dt;
            // After 50 / w the filter has forgotten its state (`(50)^4 / 24 e^-50` < 1e-14): an
            // interval longer than that (a gap) starts its last 50 / w from the steady state of
            // the input there.
            let skip = (dt - 50.0 / w).max(0.0);
            if skip > 0.0 {
                z = [at(skip), 0.0, 0.0, 0.0, 0.0];
            }
            let n = ((w * (dt - skip)) / 0.05).ceil().max(1.0) as usize;
            let h = (dt - skip) / n as f64;
            for j in 0..n {
                let t0 = skip + j as f64 * h;
                let add = |z: &[f64; 5], d: &[f64; 5], s: f64| -> [f64; 5] {
                    core::array::from_fn(|i| z[i] + s * d[i])
                };
                let k1 = f(&z, at(t0));
                let k2 = f(&add(&z, &k1, h / 2.0), at(t0 + h / 2.0));
                let k3 = f(&add(&z, &k2, h / 2.0), at(t0 + h / 2.0));
                let k4 = f(&add(&z, &k3, h), at(t0 + h));
                for i in 0..5 {
                    z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
        }
        out
    }
}
