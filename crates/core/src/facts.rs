//! The cell facts: what the world a controller runs in fixes, not the controller's tuning.
//!
//! The control period and the sensor's sample period are the cell's clock and its sensor's;
//! the cutter's flutes, the spindle speed and the nominal feed are the job's. A controller
//! file may carry values for them (so that it can be run on its own), but whoever builds a
//! cell (the simulator from its scenario, the real cell from its file) sets them from the one
//! place they are known, through [`CellFacts`], before the controller parameters are validated.
//! The facts also say who owns the stale-sensor window ([`CellFacts::stale_after_s`]).

use serde::{Deserialize, Serialize};

/// The facts of one cell. Units are in the field names (SI unless suffixed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellFacts {
    /// Control period, s (the loop's cycle: 1 ms in the paper's co-simulation, the RSI
    /// interpolation cycle on a KUKA cell).
    pub control_period_s: f64,
    /// Period of the force/torque sensor's samples, s (the controller holds a sample this long
    /// and counts staleness in it).
    pub sensor_period_s: f64,
    /// Cutter flutes (teeth).
    pub flutes: u32,
    /// Spindle speed, r/min.
    pub spindle_rpm: f64,
    /// Nominal feed along the edge, mm/s.
    pub feed_mm_s: f64,
    /// Who owns the stale-sensor window: `None`, the controller (its `safety.stale_periods`
    /// sensor periods; the simulator, whose sensor chain is the scenario's); `Some(window)`,
    /// the world, s (a cell: its watchdog's `sensor_stale_periods` loop cycles). The control
    /// cycle's safety monitor counts staleness over it either way: it is the one supervisor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stale_after_s: Option<f64>,
}

impl CellFacts {
    /// The nominal feed per tooth, m: feed / (flutes · spindle revolutions per second).
    pub fn feed_per_tooth_m(&self) -> f64 {
        self.feed_mm_s * 1e-3 / (f64::from(self.flutes) * self.spindle_rpm / 60.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feed_per_tooth_of_the_paper_cell() {
        // 5 mm/s, 4 flutes, 24000 r/min: 4 · 400 = 1600 teeth per second, 3.125 µm per tooth
        let f = CellFacts {
            control_period_s: 1e-3,
            sensor_period_s: 1e-2,
            flutes: 4,
            spindle_rpm: 24000.0,
            feed_mm_s: 5.0,
            stale_after_s: None,
        };
        assert!((f.feed_per_tooth_m() - 3.125e-6).abs() < 1e-18);
    }
}
