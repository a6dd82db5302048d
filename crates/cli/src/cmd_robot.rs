//! `railmill robot …` and `railmill bench robot`.
//!
//! (Long because it holds every `robot` subcommand, each a short function over the model.)
use std::hint::black_box;

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3, Vector6};
use railmill_robot::{
    IkOptions, JointType, JointVec, RedundancyParams, RedundancyResolver, RobotModel,
    RobotWorkspace, Wrench, crba, forward_dynamics, forward_kinematics, inverse_kinematics, rnea,
    tool_jacobian,
};
use serde_json::{Value, json};

use crate::Ctx;
use crate::output::print_json;

/// The joint count the robot commands are built for: the paper's robot (railmill-robot's
/// `Robot7`, the `paper-7dof` preset). The commands are generic over it; a robot file with
/// another count is refused by railmill-robot, naming the count it found.
const DOF: usize = 7;

/// Which robot: a preset name or a .toml / .urdf file.
#[derive(Args, Clone)]
pub struct RobotArg {
    /// Preset name (paper-7dof) or path to a .toml / .urdf robot file.
    #[arg(long, default_value = "paper-7dof")]
    robot: String,
}

/// Joint positions (m for the linear axis, rad for revolute joints), comma-separated.
#[derive(Args, Clone)]
pub struct QArg {
    /// Joint positions q1,…,q7 (SI: m, rad). Default: the robot's home posture.
    #[arg(long, allow_hyphen_values = true)]
    q: Option<String>,
}

/// Robot, joint positions and velocities, and the tool wrench: the inputs the dynamics
/// commands share.
#[derive(Args, Clone)]
pub struct StateArgs {
    #[command(flatten)]
    robot: RobotArg,
    #[command(flatten)]
    q: QArg,
    /// Joint velocities (default 0).
    #[arg(long, allow_hyphen_values = true)]
    qd: Option<String>,
    /// Wrench the environment exerts on the tool, world frame, about the tool point:
    /// fx,fy,fz,tx,ty,tz (N, N·m).
    #[arg(long, allow_hyphen_values = true)]
    wrench: Option<String>,
}

/// A parsed [`StateArgs`].
struct State<const N: usize> {
    m: RobotModel<N>,
    ws: RobotWorkspace<N>,
    q: JointVec<N>,
    qd: JointVec<N>,
    wrench: Option<Wrench>,
}

fn state<const N: usize>(a: &StateArgs) -> anyhow::Result<State<N>> {
    let (m, q, ws) = robot_at(&a.robot, &a.q)?;
    Ok(State {
        m,
        ws,
        q,
        qd: joint_vec("qd", a.qd.as_deref(), JointVec::zeros())?,
        wrench: wrench(a.wrench.as_deref())?,
    })
}

#[derive(Subcommand)]
pub enum RobotCmd {
    /// Show the robot model: joints with DH rows, limits, inertial data, tool, gravity.
    Show {
        #[command(flatten)]
        robot: RobotArg,
    },
    /// Forward kinematics: the tool pose in the world (4×4, row-major).
    Fk {
        #[command(flatten)]
        robot: RobotArg,
        #[command(flatten)]
        q: QArg,
    },
    /// The tool Jacobian (6×7, world-aligned, at the tool point, linear rows first).
    Jacobian {
        #[command(flatten)]
        robot: RobotArg,
        #[command(flatten)]
        q: QArg,
    },
    /// Inverse dynamics (RNEA): joint torques/forces.
    Rnea {
        #[command(flatten)]
        state: StateArgs,
        /// Joint accelerations (default 0).
        #[arg(long, allow_hyphen_values = true)]
        qdd: Option<String>,
    },
    /// Forward dynamics: joint accelerations for given torques.
    Aba {
        #[command(flatten)]
        state: StateArgs,
        /// Joint torques/forces (default 0).
        #[arg(long, allow_hyphen_values = true)]
        tau: Option<String>,
    },
    /// Inverse kinematics of a tool pose from a seed (--q, default home).
    Ik {
        #[command(flatten)]
        robot: RobotArg,
        #[command(flatten)]
        q: QArg,
        /// Tool position in the world, x,y,z (m).
        #[arg(long, allow_hyphen_values = true)]
        xyz: String,
        /// Tool orientation, roll,pitch,yaw (rad, R = Rz·Ry·Rx). Default: the tool pointing
        /// down with its x axis along the rail (as at home).
        #[arg(long, allow_hyphen_values = true)]
        rpy: Option<String>,
    },
}

#[derive(Args)]
pub struct BenchArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// Number of timed batches (the median is reported).
    #[arg(long, default_value_t = 101, allow_negative_numbers = true)]
    samples: usize,
    /// Calls per batch.
    #[arg(long, default_value_t = 5000, allow_negative_numbers = true)]
    iters: usize,
    /// Time the library's portable code path even where the CPU has AVX2
    /// (`railmill_robot::simd`; both paths give bit-identical results).
    #[arg(long)]
    portable: bool,
}

fn load<const N: usize>(r: &RobotArg) -> anyhow::Result<RobotModel<N>> {
    RobotModel::load(&r.robot).with_context(|| format!("loading robot `{}`", r.robot))
}

/// The robot, `--q` (default: home) checked against its limits, and a workspace: what every
/// per-state command starts from.
fn robot_at<const N: usize>(
    robot: &RobotArg,
    q: &QArg,
) -> anyhow::Result<(RobotModel<N>, JointVec<N>, RobotWorkspace<N>)> {
    let m = load(robot)?;
    let q = joint_vec("q", q.q.as_deref(), m.home())?;
    check_limits(&m, &q)?;
    let ws = RobotWorkspace::new(&m);
    Ok((m, q, ws))
}

fn parse_list(name: &str, text: &str, n: usize) -> anyhow::Result<Vec<f64>> {
    let vals: Vec<&str> = text.split(',').map(|s| s.trim()).collect();
    if vals.len() != n {
        bail!(
            "--{name}: expected {n} comma-separated values, got {}",
            vals.len()
        );
    }
    vals.iter()
        .enumerate()
        .map(|(i, s)| {
            let v: f64 = s
                .parse()
                .map_err(|_| anyhow::anyhow!("--{name}: value {} `{s}` is not a number", i + 1))?;
            if !v.is_finite() {
                bail!("--{name}: value {} is {v}; it must be finite", i + 1);
            }
            Ok(v)
        })
        .collect()
}

fn joint_vec<const N: usize>(
    name: &str,
    text: Option<&str>,
    default: JointVec<N>,
) -> anyhow::Result<JointVec<N>> {
    match text {
        None => Ok(default),
        Some(t) => Ok(JointVec::from_column_slice(&parse_list(name, t, N)?)),
    }
}

fn wrench(text: Option<&str>) -> anyhow::Result<Option<Wrench>> {
    text.map(|t| {
        let v = parse_list("wrench", t, 6)?;
        Ok(Wrench::new(
            Vector3::new(v[0], v[1], v[2]),
            Vector3::new(v[3], v[4], v[5]),
        ))
    })
    .transpose()
}

fn check_limits<const N: usize>(m: &RobotModel<N>, q: &JointVec<N>) -> anyhow::Result<()> {
    for (i, j) in m.joints().iter().enumerate() {
        if q[i] < j.q_min || q[i] > j.q_max {
            bail!(
                "--q: joint {} (`{}`) = {} is outside its limits [{:.4}, {:.4}]",
                i + 1,
                j.name,
                q[i],
                j.q_min,
                j.q_max
            );
        }
    }
    Ok(())
}

fn vec3(v: &Vector3<f64>) -> Value {
    json!([v.x, v.y, v.z])
}

fn mat3(m: &Matrix3<f64>) -> Value {
    json!(
        (0..3)
            .map(|r| (0..3).map(|c| m[(r, c)]).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    )
}

fn list<const N: usize>(v: &JointVec<N>) -> Value {
    json!(v.iter().copied().collect::<Vec<f64>>())
}

fn pose_rows(p: &Isometry3<f64>) -> Vec<Vec<f64>> {
    let h = p.to_homogeneous();
    (0..4)
        .map(|r| (0..4).map(|c| h[(r, c)]).collect())
        .collect()
}

fn show_json<const N: usize>(m: &RobotModel<N>) -> Value {
    let joints: Vec<Value> = m
        .joints()
        .iter()
        .map(|j| {
            let dh = j.dh;
            json!({
                "name": j.name,
                "type": match j.kind { JointType::Revolute => "revolute", JointType::Prismatic => "prismatic" },
                "a": dh.map(|d| d.a),
                "alpha": dh.map(|d| d.alpha),
                "d": dh.map(|d| d.d),
                "theta": dh.map(|d| d.theta),
                "offset": match j.kind {
                    JointType::Revolute => j.offset - dh.map(|d| d.theta).unwrap_or(0.0),
                    JointType::Prismatic => j.offset - dh.map(|d| d.d).unwrap_or(0.0),
                },
                "mass": j.link.mass,
                "com": vec3(&j.link.com),
                "inertia": mat3(&j.link.inertia),
                "q_min": j.q_min, "q_max": j.q_max, "qd_max": j.qd_max, "qdd_max": j.qdd_max, "tau_max": j.tau_max,
                "fixed_transform": {
                    "rotation": mat3(&j.fixed_rot),
                    "translation": vec3(&j.fixed_pos),
                },
            })
        })
        .collect();
    json!({
        "name": m.name(),
        "joints": joints,
        "tool": {
            "mass": m.tool_mass(),
            "com": vec3(&m.tool_com_flange()),
            "inertia": mat3(&m.tool_inertia_flange()),
            "flange_to_tool": pose_rows(&m.flange_to_tool()),
            "flange_to_sensor": pose_rows(&m.flange_to_sensor()),
        },
        "gravity": vec3(&m.gravity()),
        "world_from_base": pose_rows(&m.world_from_base()),
        "home": list(&m.home()),
    })
}

fn print_matrix(name: &str, rows: &[Vec<f64>]) -> anyhow::Result<()> {
    outln!("{name}:");
    for r in rows {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:>12.6}")).collect();
        outln!("  {}", cells.join(" "));
    }
    Ok(())
}

fn print_vec<const N: usize>(name: &str, v: &JointVec<N>) -> anyhow::Result<()> {
    let cells: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
    outln!("{name}: [{}]", cells.join(", "));
    Ok(())
}

pub fn run(ctx: Ctx, c: RobotCmd) -> anyhow::Result<()> {
    run_for::<DOF>(ctx, c)
}

fn run_for<const N: usize>(ctx: Ctx, c: RobotCmd) -> anyhow::Result<()> {
    match c {
        RobotCmd::Show { robot } => {
            let m = load::<N>(&robot)?;
            if ctx.json {
                return print_json(&show_json(&m));
            }
            outln!(
                "robot {} ({} joints), gravity {:?}",
                m.name(),
                m.joints().len(),
                m.gravity().as_slice()
            );
            outln!(
                "{:<12} {:<9} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9} {:>8}",
                "joint",
                "type",
                "a",
                "alpha",
                "d",
                "theta",
                "q_min",
                "q_max",
                "home",
                "mass"
            );
            for (i, j) in m.joints().iter().enumerate() {
                // a model loaded from URDF has no DH rows (its joints are frames): "–"
                let cell = |v: Option<f64>, p: usize| match v {
                    Some(x) => format!("{x:.p$}"),
                    None => "–".to_string(),
                };
                outln!(
                    "{:<12} {:<9} {:>8} {:>8} {:>8} {:>8} {:>9.3} {:>9.3} {:>9.4} {:>8.2}",
                    j.name,
                    format!("{:?}", j.kind).to_lowercase(),
                    cell(j.dh.map(|d| d.a), 4),
                    cell(j.dh.map(|d| d.alpha.to_degrees()), 2),
                    cell(j.dh.map(|d| d.d), 4),
                    cell(j.dh.map(|d| d.theta.to_degrees()), 2),
                    j.q_min,
                    j.q_max,
                    m.home()[i],
                    j.link.mass
                );
            }
            if m.joints().iter().any(|j| j.dh.is_none()) {
                outln!("(– : the model has no DH row for the joint: it was given as URDF frames)");
            }
            outln!("(a, d in m; alpha, theta in deg; q in m / rad; mass in kg)");
            outln!(
                "tool: {:.2} kg, com {:?} m (flange frame), tool point {:?} m",
                m.tool_mass(),
                m.tool_com_flange().as_slice(),
                m.flange_to_tool().translation.vector.as_slice()
            );
            Ok(())
        }
        RobotCmd::Fk { robot, q } => {
            let (m, q, mut ws) = robot_at::<N>(&robot, &q)?;
            let pose = forward_kinematics(&m, &mut ws, &q);
            let rows = pose_rows(&pose);
            if ctx.json {
                return print_json(&json!({ "q": list(&q), "pose": rows }));
            }
            print_matrix("tool pose (world, translation in m)", &rows)?;
            Ok(())
        }
        RobotCmd::Jacobian { robot, q } => {
            let (m, q, mut ws) = robot_at::<N>(&robot, &q)?;
            let j = tool_jacobian(&m, &mut ws, &q);
            let rows: Vec<Vec<f64>> = (0..6)
                .map(|r| (0..N).map(|c| j[(r, c)]).collect())
                .collect();
            if ctx.json {
                return print_json(&json!({ "q": list(&q), "jacobian": rows }));
            }
            print_matrix(
                "tool Jacobian (world-aligned, at the tool point; rows vx vy vz wx wy wz)",
                &rows,
            )?;
            Ok(())
        }
        RobotCmd::Rnea { state: st, qdd } => {
            let State {
                m,
                mut ws,
                q,
                qd,
                wrench: w,
            } = state::<N>(&st)?;
            let qdd = joint_vec("qdd", qdd.as_deref(), JointVec::zeros())?;
            let tau = rnea(&m, &mut ws, &q, &qd, &qdd, w.as_ref());
            if ctx.json {
                return print_json(&json!({ "q": list(&q), "tau": list(&tau) }));
            }
            print_vec("tau (N, N·m)", &tau)?;
            Ok(())
        }
        RobotCmd::Aba { state: st, tau } => {
            let State {
                m,
                mut ws,
                q,
                qd,
                wrench: w,
            } = state::<N>(&st)?;
            let tau = joint_vec("tau", tau.as_deref(), JointVec::zeros())?;
            let qdd = forward_dynamics(&m, &mut ws, &q, &qd, &tau, w.as_ref());
            if !qdd.iter().all(|v| v.is_finite()) {
                bail!(
                    "forward dynamics failed: the mass matrix is not positive definite at this q"
                );
            }
            if ctx.json {
                return print_json(&json!({ "q": list(&q), "qdd": list(&qdd) }));
            }
            print_vec("qdd (m/s², rad/s²)", &qdd)?;
            Ok(())
        }
        RobotCmd::Ik { robot, q, xyz, rpy } => {
            let (m, seed, mut ws) = robot_at::<N>(&robot, &q)?;
            let p = parse_list("xyz", &xyz, 3)?;
            let rot = match rpy.as_deref() {
                Some(t) => {
                    let r = parse_list("rpy", t, 3)?;
                    UnitQuaternion::from_euler_angles(r[0], r[1], r[2])
                }
                None => UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
            };
            let target = Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), rot);
            let sol = inverse_kinematics(&m, &mut ws, &target, &seed, &IkOptions::default())?;
            let pose = forward_kinematics(&m, &mut ws, &sol);
            if ctx.json {
                return print_json(&json!({ "q": list(&sol), "pose": pose_rows(&pose) }));
            }
            print_vec("q (m, rad)", &sol)?;
            let back: Vec<String> = sol.iter().map(|v| format!("{v:?}")).collect();
            outln!("as --q: {}", back.join(","));
            print_matrix("tool pose (world, translation in m)", &pose_rows(&pose))?;
            Ok(())
        }
    }
}

/// The textbook nalgebra implementation the bench compares against (shared with the criterion
/// bench and the instruction-count probe; `crates/robot/tests/it/baseline.rs` checks it computes
/// the same numbers as the library).
#[path = "../../robot/benches/baseline.rs"]
mod baseline;

/// Mean thread-CPU ns per call of one batch of `iters` calls.
#[inline(always)]
fn batch_ns(iters: usize, f: &mut impl FnMut(usize)) -> f64 {
    use railmill_robot::timing::thread_cpu_ns;
    let t0 = thread_cpu_ns();
    for k in 0..iters {
        f(k);
    }
    (thread_cpu_ns() - t0) as f64 / iters as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// One operation, library against baseline: `samples` rounds, each one batch of `iters`
/// library calls and one of baseline calls back to back (the order alternating between rounds),
/// so both see the same state of the machine. Returns (library median, baseline median, median
/// of the per-round ratios library / baseline); the ratio is what does not move with the load.
fn time_pair(
    samples: usize,
    iters: usize,
    mut lib: impl FnMut(usize),
    mut base: impl FnMut(usize),
) -> [f64; 3] {
    // Warm-up: caches, branch predictors, the CPU's clock.
    batch_ns(iters.min(2000), &mut lib);
    batch_ns(iters.min(2000), &mut base);
    let (mut l, mut b, mut r) = (vec![], vec![], vec![]);
    for s in 0..samples {
        let (tl, tb) = if s % 2 == 0 {
            let tl = batch_ns(iters, &mut lib);
            (tl, batch_ns(iters, &mut base))
        } else {
            let tb = batch_ns(iters, &mut base);
            (batch_ns(iters, &mut lib), tb)
        };
        l.push(tl);
        b.push(tb);
        r.push(tl / tb);
    }
    [median(l), median(b), median(r)]
}

pub fn bench(ctx: Ctx, a: BenchArgs) -> anyhow::Result<()> {
    use baseline::{Baseline, BaselineWs};
    if a.samples == 0 || a.iters == 0 {
        bail!("--samples and --iters must be at least 1");
    }
    let m = load::<DOF>(&a.robot)?;
    railmill_robot::simd::force_portable(a.portable);
    let code_path = if railmill_robot::simd::uses_avx2() {
        "avx2"
    } else {
        "portable"
    };
    let mut ws = RobotWorkspace::new(&m);
    let mut res = RedundancyResolver::new(&m, RedundancyParams::default())?;
    let b = Baseline::new(&m, RedundancyParams::default());
    let mut bw = BaselineWs::<DOF>::new();
    // A small set of varied states near home, cycled through so that no call sees the inputs
    // of the previous one and nothing is constant-folded.
    let states = railmill_robot::timing::bench_states(&m);
    let st = |k: usize| &states[k & 15];
    let twist = Vector6::new(0.01, 0.002, -0.003, 0.0, 0.01, 0.0);
    let (s, n) = (a.samples, a.iters);
    let fk = time_pair(
        s,
        n,
        |k| {
            black_box(forward_kinematics(&m, &mut ws, black_box(&st(k).0)));
        },
        |k| {
            black_box(b.fk(&mut bw, black_box(&st(k).0)));
        },
    );
    let fkj = time_pair(
        s,
        n,
        |k| {
            black_box(tool_jacobian(&m, &mut ws, black_box(&st(k).0)));
        },
        |k| {
            black_box(b.jacobian(&mut bw, black_box(&st(k).0)));
        },
    );
    let rn = time_pair(
        s,
        n,
        |k| {
            let x = st(k);
            black_box(rnea(&m, &mut ws, black_box(&x.0), &x.1, &x.2, None));
        },
        |k| {
            let x = st(k);
            black_box(b.rnea(&mut bw, black_box(&x.0), &x.1, &x.2));
        },
    );
    let cr = time_pair(
        s,
        n,
        |k| {
            black_box(crba(&m, &mut ws, black_box(&st(k).0)));
        },
        |k| {
            black_box(b.mass_matrix(&mut bw, black_box(&st(k).0)));
        },
    );
    let fd = time_pair(
        s,
        n,
        |k| {
            let x = st(k);
            black_box(forward_dynamics(
                &m,
                &mut ws,
                black_box(&x.0),
                &x.1,
                &x.2,
                None,
            ));
        },
        |k| {
            let x = st(k);
            black_box(b.forward_dynamics(&mut bw, black_box(&x.0), &x.1, &x.2));
        },
    );
    let dls = time_pair(
        s,
        n,
        |k| {
            black_box(res.velocity(&m, &mut ws, black_box(&st(k).0), &twist));
        },
        |k| {
            black_box(b.dls_velocity(&mut bw, black_box(&st(k).0), &twist));
        },
    );
    let rows = [
        ("fk", "forward kinematics", fk),
        ("fk_jacobian", "FK + tool Jacobian", fkj),
        ("rnea", "RNEA", rn),
        ("crba", "mass matrix (CRBA)", cr),
        ("fd", "forward dynamics", fd),
        ("dls", "DLS velocity step (Eq. 3 + 5)", dls),
    ];
    if ctx.json {
        let mut out = serde_json::Map::new();
        let mut base = serde_json::Map::new();
        let mut ratio = serde_json::Map::new();
        out.insert("robot".into(), json!(m.name()));
        for (key, _, [l, bl, r]) in rows {
            out.insert(format!("{key}_ns"), json!(l));
            base.insert(format!("{key}_ns"), json!(bl));
            ratio.insert(key.into(), json!(r));
        }
        out.insert("baseline".into(), Value::Object(base));
        out.insert("ratio".into(), Value::Object(ratio));
        out.insert("samples".into(), json!(s));
        out.insert("iters".into(), json!(n));
        out.insert("clock".into(), json!("thread_cpu"));
        out.insert("code_path".into(), json!(code_path));
        out.insert(
            "baseline_impl".into(),
            json!("textbook nalgebra, crates/robot/benches/baseline.rs"),
        );
        out.insert(
            "ratio_def".into(),
            json!(
                "median over rounds of (library batch ns / baseline batch ns), timed back to back"
            ),
        );
        return print_json(&Value::Object(out));
    }
    outln!(
        "robot {} — median thread-CPU ns per call ({s} rounds of {n} calls; library and the \
         textbook-nalgebra baseline interleaved; library code path: {code_path})",
        m.name()
    );
    outln!(
        "  {:<32} {:>9} {:>9} {:>7}",
        "",
        "library",
        "baseline",
        "ratio"
    );
    for (_, label, [l, bl, r]) in rows {
        outln!("  {label:<32} {l:>9.1} {bl:>9.1} {r:>7.3}");
    }
    Ok(())
}
