//! Parameter grids over a scenario (`railmill sweep --vary KEY=LO:HI:N`).
//!
//! A key is a dotted scenario key (`process.cosim.normal_stiffness_n_per_um`, `process.burr.height_mean_mm`,
//! `process.cut.feed_mm_s`, `sensor.rate_hz`, …). `KEY=LO:HI:N` sets the key to N values evenly
//! spaced from LO to HI; `KEY*=LO:HI:N` multiplies the scenario's own value by them (e.g.
//! `process.cosim.normal_stiffness_n_per_um*=0.5:2:4`). Every grid point is re-validated, so a bad
//! value is reported with the key and the allowed range.

use crate::scenario::{Scenario, ScenarioError};

/// One varied key.
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    pub key: String,
    pub relative: bool,
    pub values: Vec<f64>,
}

/// What is wrong with a `--vary` argument.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SweepError {
    #[error("--vary `{arg}`: {message} (expected KEY=LO:HI:N or KEY*=LO:HI:N)")]
    Syntax { arg: String, message: String },
    #[error("--vary: `{key}` is not a numeric scenario key; numeric keys: {known}")]
    UnknownKey { key: String, known: String },
    #[error(
        "--vary: `{key}` is varied twice ({first} and {second} values): the later grid would overwrite the earlier one; give each key once"
    )]
    Repeated {
        key: String,
        first: usize,
        second: usize,
    },
    #[error("--vary: the grid has {points} points ({sizes}); at most {MAX_POINTS}")]
    TooLarge { points: f64, sizes: String },
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
}

/// The largest grid [`plan`] builds: every point is a whole scenario in memory and a run.
pub const MAX_POINTS: usize = 10_000;

/// The grid of a sweep as `railmill sweep` runs it: the scenario shortened to `length_mm` when
/// given (1 ..= its length; the segments are clipped), each key varied once, at most
/// [`MAX_POINTS`] points (checked before the grid is built), every point validated.
pub fn plan(
    sc: &Scenario,
    vary: &[Vary],
    length_mm: Option<f64>,
) -> Result<Vec<GridPoint>, SweepError> {
    let mut sc = sc.clone();
    if let Some(l) = length_mm {
        railmill_core::spec::Checker::new("sweep")
            .range("length_mm", l, 1.0, sc.length_mm())
            .map_err(ScenarioError::from)?;
        sc.set_length_mm(l);
        sc.validate("--length-mm")?;
    }
    for (i, v) in vary.iter().enumerate() {
        if let Some(w) = vary[..i].iter().find(|w| w.key == v.key) {
            return Err(SweepError::Repeated {
                key: v.key.clone(),
                first: w.values.len(),
                second: v.values.len(),
            });
        }
    }
    let points = vary.iter().map(|v| v.values.len() as f64).product::<f64>();
    if points > MAX_POINTS as f64 {
        return Err(SweepError::TooLarge {
            points,
            sizes: vary
                .iter()
                .map(|v| format!("{} × {}", v.key, v.values.len()))
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    grid(&sc, vary)
}

impl Vary {
    /// Parse `KEY=LO:HI:N` / `KEY*=LO:HI:N`.
    pub fn parse(arg: &str) -> Result<Self, SweepError> {
        let syntax = |m: &str| SweepError::Syntax {
            arg: arg.to_string(),
            message: m.to_string(),
        };
        let (key, spec) = arg.split_once('=').ok_or_else(|| syntax("no `=`"))?;
        let (key, relative) = match key.strip_suffix('*') {
            Some(k) => (k.trim(), true),
            None => (key.trim(), false),
        };
        if key.is_empty() {
            return Err(syntax("empty key"));
        }
        let parts: Vec<&str> = spec.split(':').collect();
        if parts.len() != 3 {
            return Err(syntax("the range needs three fields LO:HI:N"));
        }
        let num = |s: &str, what: &str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| syntax(&format!("{what} `{s}` is not a number")))
        };
        let lo = num(parts[0], "LO")?;
        let hi = num(parts[1], "HI")?;
        let n: usize = parts[2]
            .trim()
            .parse()
            .map_err(|_| syntax(&format!("N `{}` is not a count", parts[2])))?;
        if !(1..=1000).contains(&n) {
            return Err(syntax("N must be 1..=1000"));
        }
        if n == 1 && lo != hi {
            return Err(syntax("N = 1 needs LO = HI"));
        }
        let values = (0..n)
            .map(|i| {
                if n == 1 {
                    lo
                } else {
                    lo + (hi - lo) * i as f64 / (n - 1) as f64
                }
            })
            .collect();
        Ok(Self {
            key: key.to_string(),
            relative,
            values,
        })
    }
}

/// The numeric keys of a scenario (dotted), for error messages.
pub fn numeric_keys(sc: &Scenario) -> Vec<String> {
    let v = toml::Value::try_from(sc).expect("a scenario serialises");
    let mut out = Vec::new();
    fn walk(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&p, x, out);
                }
            }
            toml::Value::Integer(_) | toml::Value::Float(_) => out.push(prefix.to_string()),
            _ => {}
        }
    }
    walk("", &v, &mut out);
    out
}

/// The value of the numeric scenario key `key`.
pub fn value(sc: &Scenario, key: &str) -> Result<f64, SweepError> {
    let root = toml::Value::try_from(sc).expect("a scenario serialises");
    let mut cur = &root;
    for p in key.split('.') {
        cur = match cur.as_table().and_then(|t| t.get(p)) {
            Some(v) => v,
            None => {
                return Err(SweepError::UnknownKey {
                    key: key.to_string(),
                    known: numeric_keys(sc).join(", "),
                });
            }
        };
    }
    match cur {
        toml::Value::Float(x) => Ok(*x),
        toml::Value::Integer(x) => Ok(*x as f64),
        _ => Err(SweepError::UnknownKey {
            key: key.to_string(),
            known: numeric_keys(sc).join(", "),
        }),
    }
}

/// The scenario with `key` set to `value` (or scaled by it when `relative`), re-validated.
pub fn apply(sc: &Scenario, key: &str, value: f64, relative: bool) -> Result<Scenario, SweepError> {
    let mut root = toml::Value::try_from(sc).expect("a scenario serialises");
    let unknown = || SweepError::UnknownKey {
        key: key.to_string(),
        known: numeric_keys(sc).join(", "),
    };
    fn lookup<'a>(v: &'a mut toml::Value, parts: &[&str]) -> Option<&'a mut toml::Value> {
        let mut cur = v;
        for p in parts {
            cur = cur.as_table_mut()?.get_mut(*p)?;
        }
        Some(cur)
    }
    let parts: Vec<&str> = key.split('.').collect();
    let entry = lookup(&mut root, &parts).ok_or_else(unknown)?;
    let new = match entry {
        toml::Value::Float(x) => toml::Value::Float(if relative { *x * value } else { value }),
        toml::Value::Integer(x) => {
            let v = if relative { *x as f64 * value } else { value };
            if v.fract() != 0.0 {
                return Err(SweepError::Syntax {
                    arg: key.to_string(),
                    message: format!("`{key}` is an integer; {v} is not"),
                });
            }
            toml::Value::Integer(v as i64)
        }
        _ => return Err(unknown()),
    };
    *entry = new;
    let origin = format!(
        "{} with {key} = {value}{}",
        sc.name,
        if relative { " (×)" } else { "" }
    );
    Ok(Scenario::from_toml_value(root, &origin)?)
}

/// One grid point: the (key, value) pairs set, and the scenario.
pub type GridPoint = (Vec<(String, f64)>, Scenario);

/// The full grid (cartesian product) of several varied keys: each point is the list of
/// (key, value) set and the scenario.
pub fn grid(sc: &Scenario, vary: &[Vary]) -> Result<Vec<GridPoint>, SweepError> {
    let mut points: Vec<GridPoint> = vec![(Vec::new(), sc.clone())];
    for v in vary {
        let mut next = Vec::with_capacity(points.len() * v.values.len());
        for (set, s) in &points {
            for &x in &v.values {
                let s2 = apply(s, &v.key, x, v.relative)?;
                let mut set2 = set.clone();
                set2.push((format!("{}{}", v.key, if v.relative { "*" } else { "" }), x));
                next.push((set2, s2));
            }
        }
        points = next;
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_ranges() {
        let v = Vary::parse("process.cosim.normal_stiffness_n_per_um*=0.5:2:4").unwrap();
        assert!(v.relative);
        assert_eq!(v.values, vec![0.5, 1.0, 1.5, 2.0]);
        assert!(Vary::parse("process.cut.feed_mm_s=3:7").is_err());
        assert!(Vary::parse("process.cut.feed_mm_s").is_err());
        assert!(
            Vary::parse("process.cut.feed_mm_s=a:7:2")
                .unwrap_err()
                .to_string()
                .contains("LO")
        );
    }

    #[test]
    fn applies_and_revalidates() {
        let sc = Scenario::preset("paper-sim").unwrap();
        let s = apply(&sc, "process.cosim.normal_stiffness_n_per_um", 2.0, true).unwrap();
        assert_eq!(
            s.process.cosim.normal_stiffness_n_per_um,
            2.0 * sc.process.cosim.normal_stiffness_n_per_um
        );
        let s = apply(&sc, "sensor.rate_hz", 250.0, false).unwrap();
        assert_eq!(s.sensor.rate_hz, 250.0);
        let e = apply(&sc, "feed.speed", 1.0, false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("feed.speed") && e.contains("process.cut.feed_mm_s"),
            "{e}"
        );
        let e = apply(&sc, "sensor.rate_hz", 5000.0, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("sensor.rate_hz") && e.contains("5000"), "{e}");
        let e = apply(&sc, "process.cutter.flutes", 2.5, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("integer"), "{e}");
    }

    #[test]
    fn grid_is_the_cartesian_product() {
        let sc = Scenario::preset("paper-sim").unwrap();
        let a = Vary::parse("process.burr.height_mean_mm=0.01:0.05:3").unwrap();
        let b = Vary::parse("process.cut.feed_mm_s=4:6:2").unwrap();
        let g = grid(&sc, &[a, b]).unwrap();
        assert_eq!(g.len(), 6);
        assert_eq!(g[5].1.process.cut.feed_mm_s, 6.0);
        assert_eq!(g[5].1.process.burr.height_mean_mm, 0.05);
    }
}
