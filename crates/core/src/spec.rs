//! The configuration kernel: one error for a value outside its allowed range, one checker
//! that produces it, and one rule for "a preset name or a file".
//!
//! [`SpecError`] names where the value came from (`origin`: a file, a preset, a command-line
//! flag), the key (`cell.period_s`), the value as written and the allowed range, so that every
//! configuration error reads the same: `origin: key = value outside range`. [`Checker`]
//! checks values against closed ranges and returns the first that is outside.
//!
//! [`load_named_or_file`] has one rule: a name among the presets is that preset; anything else
//! is a file path, read as it is written (relative to the working directory); a path that
//! cannot be read is an error that lists the presets.

use std::fmt::Display;

/// A configuration value outside its allowed range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{origin}: {key} = {value} outside {range}")]
pub struct SpecError {
    /// Where the value came from: a file path, `preset <name>`, a flag.
    pub origin: String,
    /// The key, dotted from its table (`cell.period_s`).
    pub key: String,
    /// The value as written.
    pub value: String,
    /// The allowed range (`0.0001..=0.1`, `1..=100000`, `0 < s ≤ 1e6`).
    pub range: String,
}

/// Checks the values of one configuration against their ranges.
#[derive(Debug, Clone)]
pub struct Checker<'a> {
    origin: &'a str,
}

impl<'a> Checker<'a> {
    /// A checker whose errors name `origin`.
    pub fn new(origin: &'a str) -> Self {
        Self { origin }
    }

    /// The error for `key = value`, outside `range` (written as the message shows it).
    pub fn outside(&self, key: &str, value: impl Display, range: impl Display) -> SpecError {
        SpecError {
            origin: self.origin.to_string(),
            key: key.to_string(),
            value: value.to_string(),
            range: range.to_string(),
        }
    }

    /// `value` must be finite and in `lo..=hi`.
    pub fn range(&self, key: &str, value: f64, lo: f64, hi: f64) -> Result<(), SpecError> {
        if value.is_finite() && (lo..=hi).contains(&value) {
            Ok(())
        } else {
            Err(self.outside(key, value, format_args!("{lo}..={hi}")))
        }
    }

    /// An integer `value` in `lo..=hi`.
    pub fn range_int<T: PartialOrd + Display + Copy>(
        &self,
        key: &str,
        value: T,
        lo: T,
        hi: T,
    ) -> Result<(), SpecError> {
        if (lo..=hi).contains(&value) {
            Ok(())
        } else {
            Err(self.outside(key, value, format_args!("{lo}..={hi}")))
        }
    }
}

/// What [`load_named_or_file`] found: a preset's text or a file's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Loaded {
    /// The preset of that name: its name and its text.
    Preset(&'static str, &'static str),
    /// The file at that path, read.
    File(String),
}

impl Loaded {
    /// The text.
    pub fn text(&self) -> &str {
        match self {
            Loaded::Preset(_, t) => t,
            Loaded::File(t) => t,
        }
    }
}

/// Neither a preset nor a readable file.
#[derive(Debug, thiserror::Error)]
#[error("{name:?}: not a preset and not a readable file ({source}); presets: {presets}")]
pub struct LoadError {
    /// The name or path asked for.
    pub name: String,
    /// The presets there are, comma-separated.
    pub presets: String,
    /// Why the file could not be read.
    pub source: std::io::Error,
}

/// A preset among `presets` (`(name, text)` pairs) by name, else the file at that path.
pub fn load_named_or_file(
    name_or_path: &str,
    presets: &[(&'static str, &'static str)],
) -> Result<Loaded, LoadError> {
    if let Some((n, t)) = presets.iter().find(|(n, _)| *n == name_or_path) {
        return Ok(Loaded::Preset(n, t));
    }
    std::fs::read_to_string(name_or_path)
        .map(Loaded::File)
        .map_err(|source| LoadError {
            name: name_or_path.to_string(),
            presets: presets.iter().map(|p| p.0).collect::<Vec<_>>().join(", "),
            source,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_value_outside_its_range_names_origin_key_value_and_range() {
        let c = Checker::new("cell.toml");
        assert!(c.range("cell.period_s", 0.004, 1e-4, 0.1).is_ok());
        let e = c.range("cell.period_s", -1.0, 1e-4, 0.1).unwrap_err();
        assert_eq!(
            e.to_string(),
            "cell.toml: cell.period_s = -1 outside 0.0001..=0.1"
        );
        assert_eq!((e.key.as_str(), e.value.as_str()), ("cell.period_s", "-1"));
        assert!(c.range("x", f64::NAN, 0.0, 1.0).is_err());
        assert!(c.range_int("n", 0u32, 1, 10).is_err());
        assert!(c.range_int("n", 10u32, 1, 10).is_ok());
    }

    #[test]
    fn a_preset_name_is_the_preset_and_anything_else_a_file() {
        const P: &[(&str, &str)] = &[("paper", "a = 1\n")];
        assert_eq!(
            load_named_or_file("paper", P).unwrap(),
            Loaded::Preset("paper", "a = 1\n")
        );
        let dir = std::env::temp_dir().join(format!("railmill-core-spec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("mine.toml");
        std::fs::write(&f, "b = 2\n").unwrap();
        let got = load_named_or_file(f.to_str().unwrap(), P).unwrap();
        assert_eq!(got.text(), "b = 2\n");
        let e = load_named_or_file("no-such", P).unwrap_err().to_string();
        assert!(
            e.starts_with("\"no-such\": not a preset and not a readable file"),
            "{e}"
        );
        assert!(e.ends_with("presets: paper"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
