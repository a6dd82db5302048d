//! Offline replay: re-runs the controller on the inputs a log recorded and checks that it
//! produces the recorded outputs bit for bit.

use crate::cell::{Mode, TIMING_COLUMNS, fill_row, row_len};
use crate::recorder::Log;
use nalgebra::{SVector, Vector3};
use railmill_control::hw::{JointState, WrenchSample};
use railmill_core::{CycleInput, CycleStep};
use serde::Serialize;

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("log has {got} joints, the controller has {want}")]
    Joints { got: usize, want: usize },
    #[error("log has {got} columns, expected {want} for {joints} joints")]
    Width {
        got: usize,
        want: usize,
        joints: usize,
    },
}

/// The first output that differs.
#[derive(Debug, Clone, Serialize)]
pub struct Mismatch {
    pub row: usize,
    pub column: String,
    pub recorded: f64,
    pub replayed: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    pub rows: usize,
    /// Rows in which the controller ran (and was re-run).
    pub stepped: usize,
    /// Output values compared.
    pub compared: u64,
    /// Values whose bits differ.
    pub mismatches: u64,
    pub first_mismatch: Option<Mismatch>,
    pub bit_identical: bool,
}

/// Replays `log` through `ctrl` (which must be built from the log's configuration, fresh).
pub fn replay<const N: usize, C: CycleStep<N>>(
    log: &Log,
    ctrl: &mut C,
) -> Result<ReplayReport, ReplayError> {
    if log.joints != N {
        return Err(ReplayError::Joints {
            got: log.joints,
            want: N,
        });
    }
    let w = row_len(N);
    if log.columns.len() != w {
        return Err(ReplayError::Width {
            got: log.columns.len(),
            want: w,
            joints: N,
        });
    }
    // compared range: from the first command column to the last diagnostic
    let first_out = 6 + 8 + 2 * N + 1;
    let last_out = w - TIMING_COLUMNS; // exclusive: the timing columns are not outputs
    let mut scratch = vec![0.0; w];
    let mut rep = ReplayReport {
        rows: log.rows(),
        stepped: 0,
        compared: 0,
        mismatches: 0,
        first_mismatch: None,
        bit_identical: true,
    };
    for i in 0..log.rows() {
        let r = log.row(i);
        if r[4] != 1.0 {
            continue;
        }
        rep.stepped += 1;
        let (t, dt) = (r[1], r[2]);
        let sample = (r[5] == 1.0).then(|| WrenchSample {
            force: Vector3::new(r[6], r[7], r[8]),
            torque: Vector3::new(r[9], r[10], r[11]),
            seq: r[12] as u64,
            t: r[13],
        });
        let mut q = SVector::<f64, N>::zeros();
        let mut qd = SVector::<f64, N>::zeros();
        for j in 0..N {
            q[j] = r[14 + j];
            qd[j] = r[14 + N + j];
        }
        let input = CycleInput {
            t,
            dt,
            sample,
            state: JointState {
                q,
                qd,
                t: r[14 + 2 * N],
            },
        };
        let out = ctrl.step(&input);
        fill_row(
            &mut scratch,
            r[0] as u64,
            Mode::Run,
            true,
            &input,
            out,
            0,
            0,
            0,
        );
        for c in first_out..last_out {
            rep.compared += 1;
            if scratch[c].to_bits() != r[c].to_bits() {
                rep.mismatches += 1;
                if rep.first_mismatch.is_none() {
                    rep.first_mismatch = Some(Mismatch {
                        row: i,
                        column: log.columns[c].clone(),
                        recorded: r[c],
                        replayed: scratch[c],
                    });
                }
            }
        }
    }
    rep.bit_identical = rep.mismatches == 0 && rep.stepped > 0;
    Ok(rep)
}
