//! `railmill replay`: a cell log run again through the controller, offline.

use super::{CellCtrl, ReplayArgs, build_controller};
use crate::Ctx;
use crate::output::print_json;
use anyhow::{Context, bail};
use railmill_cell::assemble::CellRail;
use railmill_cell::config::CellConfig;
use railmill_cell::recorder::Log;
use railmill_robot::JointVec;
use std::path::Path;

/// The posture the controller of a log was built at (the `[start]` the run appended).
fn log_start(cfg: &CellConfig, origin: &Path) -> anyhow::Result<JointVec<7>> {
    let st = cfg.start.as_ref().with_context(|| {
        format!(
            "{}: the embedded cell file has no [start] (not written by railmill run?)",
            origin.display()
        )
    })?;
    if st.q0.len() != 7 || !st.q0.iter().all(|v| v.is_finite()) {
        bail!(
            "{}: start.q0 must be 7 finite joint values (got {:?})",
            origin.display(),
            st.q0
        );
    }
    Ok(JointVec::from_column_slice(&st.q0))
}

pub fn replay(ctx: Ctx, a: ReplayArgs) -> anyhow::Result<()> {
    let log = Log::read(&a.log)?;
    let cfg = CellConfig::from_toml_str(
        &log.config_toml,
        &format!("{} (embedded cell file)", a.log.display()),
    )?;
    let rail = CellRail::from_config(&cfg)?;
    let r = match build_controller(rail.as_ref(), &log_start(&cfg, &a.log)?)? {
        CellCtrl::Hold(mut c) => railmill_cell::replay::replay::<7, _>(&log, c.as_mut())?,
        CellCtrl::Cycle(mut c) => railmill_cell::replay::replay::<7, _>(&log, c.as_mut())?,
    };
    // a failed print (stdout closed) never hides a replay that did not reproduce the log
    let printed = (|| -> anyhow::Result<()> {
        if ctx.json {
            print_json(&serde_json::json!({
                "replay": r,
                "partial_last_row_dropped": log.partial_last_row,
            }))?;
        } else {
            if log.partial_last_row {
                outln!(
                    "{}: the log ends in a partial row (its writing was cut short, e.g. by a crash); replayed the {} complete rows",
                    a.log.display(),
                    log.rows()
                );
            }
            outln!(
                "{}: {} rows, controller re-run on {}, {} values compared, {} differ — {}",
                a.log.display(),
                r.rows,
                r.stepped,
                r.compared,
                r.mismatches,
                if r.bit_identical {
                    "bit-identical"
                } else {
                    "NOT identical"
                }
            );
            if let Some(m) = &r.first_mismatch {
                outln!(
                    "  first difference: row {} column {}: recorded {:e}, replayed {:e}",
                    m.row,
                    m.column,
                    m.recorded,
                    m.replayed
                );
            }
        }
        Ok(())
    })();
    if !r.bit_identical {
        bail!("replay did not reproduce the log");
    }
    printed
}
