//! The lockstep schedule: which hand-offs happen at dynamics tick `k`.
//!
//! Base tick = the dynamics step `dt = 1 / dynamics_hz`. Aero runs every `aero_every` ticks, the controller every
//! `controller_every`, a trajectory row is written every `output_every`. At tick `k` (k = 0 ..= total_ticks):
//! 1. dynamics publishes `State(k)` if the controller or aero runs at `k`;
//! 2. on a controller tick the controller turns `State(k)` into `FlapCommand(k)`;
//! 3. on an aero tick aero takes `State(k)` and `FlapCommand(c)`, `c` the last controller tick `<= k`, and
//!    publishes `Forces(k)`;
//! 4. dynamics takes `Forces(k)` on an aero tick (otherwise holds the last: zero-order hold), records the row if
//!    `k` is an output tick, and integrates to `k + 1` unless `k` is the last tick.
//!
//! Every wait is for an exact step number, so the interleaving of the processes cannot change a single bit of the
//! result. The same [`TickPlan`] drives the three-process run and the in-process runner.

/// What happens at one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickPlan {
    /// Dynamics publishes State(k) (someone needs it).
    pub state: bool,
    pub controller: bool,
    pub aero: bool,
    /// A trajectory row is written.
    pub output: bool,
    /// The step whose FlapCommand aero uses (the last controller tick <= k).
    pub flap_step: u64,
    /// Dynamics integrates after this tick (false only on the last tick).
    pub integrate: bool,
}

/// The tick arithmetic of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    pub dynamics_hz: u64,
    /// Tick length, integer nanoseconds.
    pub dt_ns: u64,
    /// Tick length, s (`1 / dynamics_hz`, the value the integrator uses).
    pub dt_s: f64,
    /// Number of integration steps; ticks run 0 ..= total_ticks.
    pub total_ticks: u64,
    pub aero_every: u64,
    pub controller_every: u64,
    pub output_every: u64,
}

/// A rate or duration the schedule cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    #[error("{rate} Hz does not divide 1e9 ns: the tick must be a whole number of nanoseconds")]
    TickNotWholeNs { rate: u64 },
    #[error("{rate} Hz does not divide dynamics_hz = {dynamics} Hz (rates must be integer divisors of the tick)")]
    NotDivisor { field: &'static str, rate: u64, dynamics: u64 },
    #[error("{duration} s is not a whole number of dynamics ticks of {dt} s")]
    NotWholeTicks { duration: f64, dt: f64 },
    #[error("must be > 0, got {0}")]
    NotPositive(f64),
}

impl ScheduleError {
    /// The scenario key the error is about.
    pub fn field(&self) -> &'static str {
        match self {
            ScheduleError::TickNotWholeNs { .. } => "rates.dynamics_hz",
            ScheduleError::NotDivisor { field, .. } => field,
            ScheduleError::NotWholeTicks { .. } | ScheduleError::NotPositive(_) => "duration",
        }
    }
}

impl Schedule {
    pub fn new(rates: &crate::scenario::Rates, duration_s: f64) -> Result<Schedule, ScheduleError> {
        let d = rates.dynamics_hz;
        if d == 0 || 1_000_000_000 % d != 0 {
            return Err(ScheduleError::TickNotWholeNs { rate: d });
        }
        let every = |field: &'static str, rate: u64| {
            if rate == 0 || rate > d || !d.is_multiple_of(rate) {
                Err(ScheduleError::NotDivisor { field, rate, dynamics: d })
            } else {
                Ok(d / rate)
            }
        };
        let aero_every = every("rates.aero_hz", rates.aero_hz)?;
        let controller_every = every("rates.controller_hz", rates.controller_hz)?;
        let output_every = every("rates.output_hz", rates.output_hz)?;
        if !(duration_s > 0.0 && duration_s.is_finite()) {
            return Err(ScheduleError::NotPositive(duration_s));
        }
        let ticks = duration_s * d as f64;
        let total = ticks.round();
        if (ticks - total).abs() > 1e-6 || total < 1.0 {
            return Err(ScheduleError::NotWholeTicks { duration: duration_s, dt: 1.0 / d as f64 });
        }
        Ok(Schedule {
            dynamics_hz: d,
            dt_ns: 1_000_000_000 / d,
            dt_s: 1.0 / d as f64,
            total_ticks: total as u64,
            aero_every,
            controller_every,
            output_every,
        })
    }

    /// The hand-offs of tick `k`.
    #[inline]
    pub fn plan(&self, k: u64) -> TickPlan {
        let controller = k.is_multiple_of(self.controller_every);
        let aero = k.is_multiple_of(self.aero_every);
        TickPlan {
            state: controller || aero,
            controller,
            aero,
            output: k.is_multiple_of(self.output_every),
            flap_step: k - k % self.controller_every,
            integrate: k < self.total_ticks,
        }
    }

    /// The plans of ticks `0 ..= total_ticks` in order, `(k, plan(k))`, from counters instead of the three
    /// remainders per tick that [`Schedule::plan`] takes (a 64-bit division costs tens of cycles, as much as the
    /// rest of a dynamics-only tick). The same plans, tested against `plan`.
    pub fn ticks(&self) -> Ticks {
        Ticks { sched: *self, k: 0, to_controller: 0, to_aero: 0, to_output: 0, flap_step: 0 }
    }

    /// Simulated time of tick `k`, integer ns.
    #[inline]
    pub fn sim_time_ns(&self, k: u64) -> u64 {
        k * self.dt_ns
    }

    /// Simulated time of tick `k`, s: the integer nanoseconds divided by 1e9 (correctly rounded, the same in
    /// every process and language).
    #[inline]
    pub fn time_s(&self, k: u64) -> f64 {
        (k * self.dt_ns) as f64 / 1e9
    }

    /// Number of ticks `0 ..= total_ticks` on which a stage with period `every` runs.
    pub fn count(&self, every: u64) -> u64 {
        self.total_ticks / every + 1
    }

    /// Simulated duration, s.
    pub fn duration_s(&self) -> f64 {
        self.time_s(self.total_ticks)
    }
}

/// Iterator of [`Schedule::ticks`].
#[derive(Debug, Clone)]
pub struct Ticks {
    sched: Schedule,
    k: u64,
    /// Ticks until the next controller, aero and output tick (0: this one).
    to_controller: u64,
    to_aero: u64,
    to_output: u64,
    flap_step: u64,
}

impl Iterator for Ticks {
    type Item = (u64, TickPlan);

    #[inline]
    fn next(&mut self) -> Option<(u64, TickPlan)> {
        let k = self.k;
        let s = &self.sched;
        if k > s.total_ticks {
            return None;
        }
        let controller = self.to_controller == 0;
        let aero = self.to_aero == 0;
        let output = self.to_output == 0;
        if controller {
            self.flap_step = k;
        }
        let plan = TickPlan {
            state: controller || aero,
            controller,
            aero,
            output,
            flap_step: self.flap_step,
            integrate: k < s.total_ticks,
        };
        let countdown = |left: u64, every: u64| if left == 0 { every - 1 } else { left - 1 };
        self.to_controller = countdown(self.to_controller, s.controller_every);
        self.to_aero = countdown(self.to_aero, s.aero_every);
        self.to_output = countdown(self.to_output, s.output_every);
        self.k = k + 1;
        Some((k, plan))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Rates;

    #[test]
    fn default_rates_give_the_textbook_counts() {
        let s = Schedule::new(&Rates::default(), 60.0).unwrap();
        assert_eq!((s.dt_ns, s.total_ticks), (1_000_000, 60_000));
        assert_eq!((s.aero_every, s.controller_every, s.output_every), (4, 10, 10));
        // 60 s at 250 Hz = 15000 intervals, 15001 evaluations counting both ends.
        assert_eq!(s.count(s.aero_every), 15_001);
        assert_eq!(s.count(s.controller_every), 6_001);
        let p = s.plan(10);
        assert!(p.controller && !p.aero && p.state && p.output && p.flap_step == 10);
        let p = s.plan(12);
        assert!(!p.controller && p.aero && p.state && !p.output && p.flap_step == 10);
        let p = s.plan(13);
        assert!(!p.state && p.integrate && p.flap_step == 10);
        assert!(!s.plan(60_000).integrate && s.plan(59_999).integrate);
        assert_eq!(s.time_s(1234), 1.234);
        assert_eq!(s.duration_s(), 60.0);
    }

    /// The counters give exactly the remainders' plans, for rates that are and are not multiples of each other.
    #[test]
    fn ticks_are_the_plans() {
        for (d, a, c, o, dur) in [(1000, 250, 100, 100, 0.2), (1000, 1000, 1000, 1000, 0.01), (1000, 200, 125, 8, 1.0), (8, 2, 4, 1, 3.0)] {
            let r = Rates { dynamics_hz: d, aero_hz: a, controller_hz: c, output_hz: o };
            let s = Schedule::new(&r, dur).unwrap();
            let got: Vec<(u64, TickPlan)> = s.ticks().collect();
            let want: Vec<(u64, TickPlan)> = (0..=s.total_ticks).map(|k| (k, s.plan(k))).collect();
            assert_eq!(got, want, "rates {d}/{a}/{c}/{o}");
        }
    }

    #[test]
    fn bad_rates_are_named() {
        let r = Rates { aero_hz: 300, ..Rates::default() };
        assert_eq!(Schedule::new(&r, 1.0).unwrap_err().field(), "rates.aero_hz");
        let r = Rates { output_hz: 2000, ..Rates::default() };
        assert_eq!(Schedule::new(&r, 1.0).unwrap_err().field(), "rates.output_hz");
        let r = Rates { dynamics_hz: 3, aero_hz: 1, controller_hz: 1, output_hz: 1 };
        assert!(matches!(Schedule::new(&r, 1.0), Err(ScheduleError::TickNotWholeNs { rate: 3 })));
        assert!(matches!(Schedule::new(&Rates::default(), 0.0005), Err(ScheduleError::NotWholeTicks { .. })));
    }
}
