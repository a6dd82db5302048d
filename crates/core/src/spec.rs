//! The configuration kernel: one error for a value outside its allowed range, one checker
//! that produces it, one registry of embedded presets per kind, one rule for "a preset name
//! or a file", and [`params!`](crate::params), which declares a section of parameters once.
//!
//! [`SpecError`] names where the value came from (`origin`: a file, a preset, a command-line
//! flag), the key (`cell.period_s`), the value as written and the allowed range, so that every
//! configuration error reads the same: `origin: key = value outside range`. [`Checker`]
//! checks values against a [`Range`] and returns the first that is outside.
//!
//! [`Presets`] is the one list of a kind's embedded presets (the files under `presets/<kind>/`)
//! that both the loaders and the `presets list` command read. [`Presets::load`] (and
//! [`load_named_or_file`]) has one rule: a name among the presets is that preset; anything
//! else is a file path, read as it is written (relative to the working directory); a path that
//! cannot be read is an error that lists the presets.
//!
//! [`params!`](crate::params) declares a section of parameters once, each field with its type,
//! default, unit, allowed range and doc; the struct (serde, unknown keys refused), its
//! `Default`, its range checks and its documentation table ([`ParamDoc`]) come from that one
//! declaration, in the spirit of ros2's generate_parameter_library. [`slewed!`](crate::slewed)
//! declares a settings struct whose every field says whether it slews or snaps on a parameter
//! change, so that the slew code cannot miss a field.
//!
//! (The kernel in one file: the `params!` macro expands to the checker and registry beside it;
//! about 320 lines are its tests.)

use std::fmt::{self, Display};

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
    /// The allowed range (`0.0001..=0.1`, `0 < x ≤ 1e6`, `x > 0`), and why when another key
    /// sets a bound (`0..=6: up to cutter.diameter_mm`).
    pub range: String,
}

/// The allowed range of one number. Every range but [`Range::Any`] also requires a finite
/// value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// `lo ≤ x ≤ hi`, written `lo..=hi`.
    Closed(f64, f64),
    /// `lo < x < hi`.
    Open(f64, f64),
    /// `lo < x ≤ hi`.
    AboveTo(f64, f64),
    /// `lo ≤ x < hi`.
    Below(f64, f64),
    /// `x > 0`.
    Positive,
    /// `x ≥ 0`.
    NonNegative,
    /// Any value, not checked (a doc row of a flag or a choice).
    Any,
}

impl Range {
    /// Whether `v` is allowed.
    pub fn contains(&self, v: f64) -> bool {
        match *self {
            Range::Any => true,
            _ if !v.is_finite() => false,
            Range::Closed(lo, hi) => lo <= v && v <= hi,
            Range::Open(lo, hi) => lo < v && v < hi,
            Range::AboveTo(lo, hi) => lo < v && v <= hi,
            Range::Below(lo, hi) => lo <= v && v < hi,
            Range::Positive => v > 0.0,
            Range::NonNegative => v >= 0.0,
        }
    }
}

impl Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Range::Closed(lo, hi) => write!(f, "{lo}..={hi}"),
            Range::Open(lo, hi) => write!(f, "{lo} < x < {hi}"),
            Range::AboveTo(lo, hi) => write!(f, "{lo} < x ≤ {hi}"),
            Range::Below(lo, hi) => write!(f, "{lo} ≤ x < {hi}"),
            Range::Positive => f.write_str("x > 0"),
            Range::NonNegative => f.write_str("x ≥ 0"),
            Range::Any => f.write_str("any"),
        }
    }
}

/// A number a [`Range`] can check (the integer types of configuration files, and `f64`).
pub trait SpecNumber: Copy + Display {
    /// The value as an `f64` (exact for the integers configuration files hold).
    fn spec_f64(self) -> f64;
}
impl SpecNumber for f64 {
    fn spec_f64(self) -> f64 {
        self
    }
}
impl SpecNumber for u32 {
    fn spec_f64(self) -> f64 {
        f64::from(self)
    }
}
impl SpecNumber for usize {
    fn spec_f64(self) -> f64 {
        self as f64
    }
}
impl SpecNumber for i32 {
    fn spec_f64(self) -> f64 {
        f64::from(self)
    }
}
impl SpecNumber for i64 {
    fn spec_f64(self) -> f64 {
        self as f64
    }
}
impl SpecNumber for u64 {
    fn spec_f64(self) -> f64 {
        self as f64
    }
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

    /// The origin its errors name.
    pub fn origin(&self) -> &'a str {
        self.origin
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

    /// `value` must lie in `range`; returns it.
    pub fn check<T: SpecNumber>(&self, key: &str, value: T, range: Range) -> Result<T, SpecError> {
        if range.contains(value.spec_f64()) {
            Ok(value)
        } else {
            Err(self.outside(key, value, range))
        }
    }

    /// [`Checker::check`] with a bound that another key sets: `why` follows the range in the
    /// message (`0..=2: up to cutter.diameter_mm`).
    pub fn check_because<T: SpecNumber>(
        &self,
        key: &str,
        value: T,
        range: Range,
        why: impl Display,
    ) -> Result<T, SpecError> {
        if range.contains(value.spec_f64()) {
            Ok(value)
        } else {
            Err(self.outside(key, value, format_args!("{range}: {why}")))
        }
    }

    /// `value` must be finite and in `lo..=hi`; returns it.
    pub fn range(&self, key: &str, value: f64, lo: f64, hi: f64) -> Result<f64, SpecError> {
        self.check(key, value, Range::Closed(lo, hi))
    }

    /// `value` in `lo..=hi`, a bound set by another key (`why` names it).
    pub fn range_because(
        &self,
        key: &str,
        value: f64,
        (lo, hi): (f64, f64),
        why: impl Display,
    ) -> Result<f64, SpecError> {
        self.check_because(key, value, Range::Closed(lo, hi), why)
    }

    /// `value` finite and `> 0`.
    pub fn positive(&self, key: &str, value: f64) -> Result<f64, SpecError> {
        self.check(key, value, Range::Positive)
    }

    /// `value` finite and `≥ 0`.
    pub fn nonneg(&self, key: &str, value: f64) -> Result<f64, SpecError> {
        self.check(key, value, Range::NonNegative)
    }

    /// An integer `value` in `lo..=hi`.
    pub fn range_int<T: PartialOrd + Display + Copy>(
        &self,
        key: &str,
        value: T,
        lo: T,
        hi: T,
    ) -> Result<T, SpecError> {
        if (lo..=hi).contains(&value) {
            Ok(value)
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

impl LoadError {
    /// Whether the name reads as a preset name that is not one (no such file, and no `/`
    /// or `.` in it), rather than as a path that cannot be read: the loaders report the first
    /// as an unknown preset listing the presets, the second as the file's I/O error.
    pub fn is_unknown_name(&self) -> bool {
        self.source.kind() == std::io::ErrorKind::NotFound && !self.name.contains(['/', '\\', '.'])
    }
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

/// The embedded presets of one kind: the files `presets/<kind>/<name>.<ext>`, each as its
/// name and text. The one list that a kind's loader and the `presets list` command read.
#[derive(Debug, Clone, Copy)]
pub struct Presets {
    /// The folder under `presets/` (`robot`, `rail`, `scenario`, `controller`, `cell`).
    pub kind: &'static str,
    /// The files' extension, without the dot (`toml`).
    pub ext: &'static str,
    /// `(name, text)`, in the order the kind lists them.
    pub list: &'static [(&'static str, &'static str)],
}

impl Presets {
    /// The names, in order.
    pub fn names(&self) -> Vec<&'static str> {
        self.list.iter().map(|(n, _)| *n).collect()
    }

    /// The text of the preset `name`.
    pub fn get(&self, name: &str) -> Option<&'static str> {
        self.list.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
    }

    /// The path of the preset `name` in the repository (`presets/rail/paper-sim.toml`): the
    /// origin its errors name.
    pub fn path(&self, name: &str) -> String {
        format!("presets/{}/{name}.{}", self.kind, self.ext)
    }

    /// The preset `name_or_path`, else the file at that path ([`load_named_or_file`]).
    pub fn load(&self, name_or_path: &str) -> Result<Loaded, LoadError> {
        load_named_or_file(name_or_path, self.list)
    }
}

/// One row of a parameter section's documentation, as [`params!`](crate::params) declares it.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamDoc {
    /// `section.key`.
    pub key: &'static str,
    /// The Rust type (`f64`, `u32`, `bool`, an enum's name).
    pub ty: &'static str,
    /// The unit (`kg`, `N/m`, `1/s`; empty for a number without one).
    pub unit: &'static str,
    /// The allowed range for these parameters (a bound may come from another key).
    pub range: Range,
    /// The doc comment, its lines joined.
    pub doc: String,
}

/// The default of a declared field (internal to [`params!`](crate::params)).
#[doc(hidden)]
#[macro_export]
macro_rules! __param_default {
    () => {
        compile_error!("a params! field needs `= default` unless the section has `default(...)`")
    };
    ($e:expr) => {
        $e
    };
}

/// A default in a `required` section (internal to [`params!`](crate::params)).
#[doc(hidden)]
#[macro_export]
macro_rules! __param_no_default {
    ($e:expr) => {
        compile_error!(
            "a `required` params! section has no Default: mark a field that may be left out \
             #[serde(default)] (its type's default) instead of `= default`"
        );
    };
}

/// The range of a declared field (internal to [`params!`](crate::params)).
#[doc(hidden)]
#[macro_export]
macro_rules! __param_range {
    () => {
        $crate::spec::Range::Any
    };
    ($e:expr) => {
        $e
    };
}

/// The error type of a declared section's `check` (internal to [`params!`](crate::params)).
#[doc(hidden)]
#[macro_export]
macro_rules! __param_error {
    () => {
        $crate::spec::SpecError
    };
    ($t:ty) => {
        $t
    };
}

/// The text a declared range's message adds (internal to [`params!`](crate::params)).
#[doc(hidden)]
#[macro_export]
macro_rules! __param_why {
    () => {
        None
    };
    ($why:expr) => {
        Some(&$why as &dyn std::fmt::Display)
    };
}

/// The order a declared section checks its fields in (internal to [`params!`](crate::params)):
/// the declaration's, or the section's `order(..)`, which must name every field once.
#[doc(hidden)]
#[macro_export]
macro_rules! __param_order {
    ($one:ident [] [$($field:ident)*]) => {
        $( $one!($field); )*
    };
    ($one:ident [$($order:ident)+] [$($field:ident)*]) => {
        const _: () = assert!(
            $crate::spec::same_names(&[$(stringify!($order)),+], &[$(stringify!($field)),*]),
            "a params! section's order(..) must name every field once"
        );
        $( $one!($order); )+
    };
}

/// Whether two names are equal (evaluated at compile time).
#[doc(hidden)]
pub const fn eq(x: &str, y: &str) -> bool {
    let (x, y) = (x.as_bytes(), y.as_bytes());
    if x.len() != y.len() {
        return false;
    }
    let mut i = 0;
    while i < x.len() {
        if x[i] != y[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// Whether `a` and `b` hold the same names, each once (the check of a section's `order(..)`,
/// evaluated at compile time).
#[doc(hidden)]
pub const fn same_names(a: &[&str], b: &[&str]) -> bool {
    const fn count(n: &str, l: &[&str]) -> usize {
        let (mut i, mut k) = (0, 0);
        while i < l.len() {
            if eq(n, l[i]) {
                k += 1;
            }
            i += 1;
        }
        k
    }
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < b.len() {
        if count(b[i], a) != 1 || count(b[i], b) != 1 {
            return false;
        }
        i += 1;
    }
    true
}

/// How a settings struct built by [`slewed!`](crate::slewed)'s `from(..)` reads a key declared
/// in a unit (the loop computes in SI, angular frequencies in rad/s): N/mm → N/m (`× 1000`),
/// mm, mm/s, mm/s² → m, m/s, m/s² (`÷ 1000`), Hz → rad/s (`2π ×`); every other unit as it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scale {
    /// The value as declared.
    One,
    /// `x * s`.
    Mul(f64),
    /// `x / s`.
    Div(f64),
    /// `2π · x` (Hz → rad/s).
    Angular,
}

impl Scale {
    /// The scale a declared unit reads with (see [`Scale`]).
    pub const fn of_unit(unit: &str) -> Self {
        if eq(unit, "N/mm") {
            Self::Mul(1000.0)
        } else if eq(unit, "mm") || eq(unit, "mm/s") || eq(unit, "mm/s²") {
            Self::Div(1000.0)
        } else if eq(unit, "Hz") {
            Self::Angular
        } else {
            Self::One
        }
    }

    /// Whether the value is read as it is.
    pub const fn is_one(self) -> bool {
        matches!(self, Self::One)
    }

    /// `x` in the settings' unit.
    #[inline(always)]
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Self::One => x,
            Self::Mul(s) => x * s,
            Self::Div(s) => x / s,
            Self::Angular => 2.0 * std::f64::consts::PI * x,
        }
    }
}

/// A value a declared range checks: a number ([`SpecNumber`]), each element of an array or a
/// `Vec` of numbers (the key indexed, `origin_m[1]`), or an optional number when it is set.
pub trait SpecValue {
    /// Every number in `self` must lie in `range`; `why` (if any) follows the range in the
    /// message, as [`Checker::check_because`] writes it.
    fn check_value(
        &self,
        c: &Checker,
        key: &str,
        range: Range,
        why: Option<&dyn Display>,
    ) -> Result<(), SpecError>;
}

impl<T: SpecNumber> SpecValue for T {
    fn check_value(
        &self,
        c: &Checker,
        key: &str,
        range: Range,
        why: Option<&dyn Display>,
    ) -> Result<(), SpecError> {
        match why {
            None => c.check(key, *self, range).map(drop),
            Some(why) => c.check_because(key, *self, range, why).map(drop),
        }
    }
}

impl<T: SpecNumber, const N: usize> SpecValue for [T; N] {
    fn check_value(
        &self,
        c: &Checker,
        key: &str,
        range: Range,
        why: Option<&dyn Display>,
    ) -> Result<(), SpecError> {
        for (i, v) in self.iter().enumerate() {
            v.check_value(c, &format!("{key}[{i}]"), range, why)?;
        }
        Ok(())
    }
}

impl<T: SpecNumber> SpecValue for Vec<T> {
    fn check_value(
        &self,
        c: &Checker,
        key: &str,
        range: Range,
        why: Option<&dyn Display>,
    ) -> Result<(), SpecError> {
        self.as_slice()
            .iter()
            .enumerate()
            .try_for_each(|(i, v)| v.check_value(c, &format!("{key}[{i}]"), range, why))
    }
}

impl<T: SpecNumber> SpecValue for Option<T> {
    fn check_value(
        &self,
        c: &Checker,
        key: &str,
        range: Range,
        why: Option<&dyn Display>,
    ) -> Result<(), SpecError> {
        match self {
            Some(v) => v.check_value(c, key, range, why),
            None => Ok(()),
        }
    }
}

/// Declares a section of parameters once: the struct, its `Default`, its range checks and its
/// documentation.
///
/// ```
/// railmill_core::params! {
///     /// The loop.
///     pub struct LoopParams in "loop", ranges(p: LoopParams) {
///         /// Control period.
///         pub dt_s: f64 = 0.001, "s", Range::Closed(1e-5, 0.1);
///         /// Samples averaged.
///         pub tare: u32 = 20, "", Range::Closed(0.0, 1e5);
///         /// At least the period: the bound another key sets is named in the message.
///         pub hold_s: f64 = 0.01, "s", Range::Closed(p.dt_s, 1.0), because "from loop.dt_s";
///         /// A flag: no range.
///         pub on: bool = true, "";
///     }
/// }
/// let p = LoopParams::default();
/// assert!(p.check(&railmill_core::spec::Checker::new("t"), &p).is_ok());
/// assert_eq!(LoopParams::docs(&p)[0].key, "loop.dt_s");
/// let short = LoopParams { hold_s: 1e-4, ..p.clone() };
/// assert_eq!(
///     short.check(&railmill_core::spec::Checker::new("t"), &short).unwrap_err().to_string(),
///     "t: loop.hold_s = 0.0001 outside 0.001..=1: from loop.dt_s"
/// );
/// ```
///
/// Each field: doc, `name: Type = default, "unit", range;` (the range a
/// [`Range`] expression that may read the context `p`, the whole configuration, for bounds
/// that other keys set, optionally followed by `, because "why"`, the text the message adds
/// after the range; no range: not checked). A field's type is any serde type; a field with a
/// range is a [`SpecValue`]: a number, an array or a `Vec` of numbers (each element checked,
/// the key indexed) or an `Option` of a number (checked when set). A field may end with
/// `=> hook`, a function called as `hook(&section, &checker, &ctx)` after the field's range
/// that returns the section's error type (a check of that key against others that is not a
/// range, or of a list's entries).
///
/// After `ranges(..)`, in this order and each optional:
/// * `default(expr)`: the section's default comes from elsewhere (a tuning procedure), and the
///   fields' defaults are left out;
/// * `order(a, b, ..)`: the order `check` checks the fields in, when a bound must be checked
///   before the key it bounds but the fields (and so the file written back) keep another
///   order; it names every field once (checked at compile time);
/// * `error(Type)`: the error `check` returns (any type `From<SpecError>`; the hooks return
///   it), instead of [`SpecError`].
///
/// A section written `required pub struct ..` (after its doc) has keys a file must give: no
/// `Default`, no serde default for the whole table, and no `= default` on its fields; a field
/// that may be left out carries `#[serde(default)]` (after its doc), and any `#[serde(..)]`
/// attribute passes to the struct's field.
///
/// `check` checks the fields in their order and stops at the first error; checks that tie
/// several keys together are the configuration's own, after it.
#[macro_export]
macro_rules! params {
    (@default [required] $name:ident { } $( $field:ident { $($default:expr)? } )*) => {
        $( $( $crate::__param_no_default!($default); )? )*
    };
    (@default [] $name:ident { } $( $field:ident { $($default:expr)? } )*) => {
        impl Default for $name {
            fn default() -> Self {
                Self {
                    $( $field: $crate::__param_default!($($default)?), )*
                }
            }
        }
    };
    (@default [] $name:ident { $sdefault:expr } $( $field:ident { $($default:expr)? } )*) => {
        impl Default for $name {
            fn default() -> Self {
                $sdefault
            }
        }
    };
    (@struct [] $(#[$meta:meta])* $vis:vis struct $name:ident { $($body:tt)* }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields, default)]
        $vis struct $name { $($body)* }
    };
    (@struct [required] $(#[$meta:meta])* $vis:vis struct $name:ident { $($body:tt)* }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        $vis struct $name { $($body)* }
    };
    (
        @section [$($mode:ident)?]
        $(#[$meta:meta])*
        $vis:vis struct $name:ident in $section:literal, ranges($ctx:ident: $cty:ty)
            $(, default($sdefault:expr))? $(, order($($order:ident),+ $(,)?))?
            $(, error($err:ty))? {
            $(
                $(#[doc = $doc:literal])*
                $(#[serde($($sattr:tt)*)])*
                $fvis:vis $field:ident : $ty:ty $(= $default:expr)?, $unit:literal
                    $(, $range:expr $(, because $why:expr)?)? $(=> $hook:expr)?;
            )*
        }
    ) => {
        $crate::params!(@struct [$($mode)?] $(#[$meta])* $vis struct $name {
            $(
                $(#[doc = $doc])*
                $(#[serde($($sattr)*)])*
                $fvis $field: $ty,
            )*
        });

        $crate::params!(@default [$($mode)?] $name { $($sdefault)? } $( $field { $($default)? } )*);

        impl $name {
            /// Checks every field against its declared range (and its hook, if any); errors
            /// name `section.key`.
            #[allow(unused_variables)]
            pub fn check(
                &self,
                c: &$crate::spec::Checker,
                $ctx: &$cty,
            ) -> Result<(), $crate::__param_error!($($err)?)> {
                #[allow(unused_imports)]
                use $crate::spec::{Range, SpecValue};
                macro_rules! __check_field {
                    $(
                        ($field) => {
                            $(
                                self.$field.check_value(
                                    c,
                                    concat!($section, ".", stringify!($field)),
                                    $range,
                                    $crate::__param_why!($($why)?),
                                )?;
                            )?
                            $( ($hook)(self, c, $ctx)?; )?
                        };
                    )*
                }
                $crate::__param_order!(__check_field [$($($order)+)?] [$($field)*]);
                Ok(())
            }

            /// The [`Scale`]($crate::spec::Scale) a settings struct reads `key` with (from its
            /// declared unit); a key not declared here fails the build where it is evaluated
            /// as a constant.
            #[allow(dead_code)]
            pub const fn scale_of(key: &str) -> $crate::spec::Scale {
                $(
                    if $crate::spec::eq(key, stringify!($field)) {
                        return $crate::spec::Scale::of_unit($unit);
                    }
                )*
                panic!("not a key of this section")
            }

            /// The section's documentation: one row per field, its range evaluated for `ctx`.
            #[allow(unused_variables)]
            pub fn docs($ctx: &$cty) -> Vec<$crate::spec::ParamDoc> {
                #[allow(unused_imports)]
                use $crate::spec::Range;
                vec![$(
                    $crate::spec::ParamDoc {
                        key: concat!($section, ".", stringify!($field)),
                        ty: stringify!($ty),
                        unit: $unit,
                        range: $crate::__param_range!($($range)?),
                        doc: {
                            let lines: &[&str] = &[$($doc),*];
                            lines.iter().map(|l| l.trim()).collect::<Vec<_>>().join(" ")
                        },
                    },
                )*]
            }
        }
    };
    ($(#[$meta:meta])* required $vis:vis struct $($rest:tt)*) => {
        $crate::params!(@section [required] $(#[$meta])* $vis struct $($rest)*);
    };
    ($(#[$meta:meta])* $vis:vis struct $($rest:tt)*) => {
        $crate::params!(@section [] $(#[$meta])* $vis struct $($rest)*);
    };
}

/// Declares a settings struct whose every field either slews toward a new value on a
/// parameter change (`slew`, an `f64` moved by `x += a·(target − x)`) or snaps to it (`snap`),
/// and generates `slew_toward(&mut self, target, a)`: a field added without a kind does not
/// compile, so no field is left out of the slew.
///
/// ```
/// railmill_core::slewed! {
///     #[derive(Debug, Clone, Copy, PartialEq)]
///     pub struct Gains {
///         slew pub k: f64,
///         snap pub on: bool,
///     }
/// }
/// let mut g = Gains { k: 0.0, on: false };
/// g.slew_toward(&Gains { k: 1.0, on: true }, 0.5);
/// assert_eq!(g, Gains { k: 0.5, on: true });
/// ```
///
/// With `from(p: Section, args..)` after the name it also generates `from_params(&p, args..)`:
/// a field `[key]` reads `p.key` in the settings' unit ([`Scale`] of the key's declared unit; a
/// `snap` field only from a key read as it is), a field `= expr` is computed as written (a value
/// gated by a switch, derived from several keys, or set at run time).
///
/// ```
/// railmill_core::params! {
///     pub struct Sec in "sec", ranges(p: Sec) {
///         pub k_n_per_mm: f64 = 2.0, "N/mm";
///         pub on: bool = true, "";
///     }
/// }
/// railmill_core::slewed! {
///     pub struct Gains from(p: Sec, gain: f64) {
///         slew pub k: f64 [k_n_per_mm],
///         snap pub on: bool [on],
///         slew pub g: f64 = if p.on { gain } else { 0.0 },
///     }
/// }
/// let g = Gains::from_params(&Sec::default(), 3.0);
/// assert_eq!((g.k, g.on, g.g), (2000.0, true, 3.0));
/// ```
#[macro_export]
macro_rules! slewed {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident from($p:ident: $pty:ty $(, $arg:ident: $aty:ty)* $(,)?) {
            $(
                $(#[$fmeta:meta])*
                $kind:ident $fvis:vis $field:ident : $ty:ty $([$key:ident])? $(= $val:expr)?,
            )*
        }
    ) => {
        $crate::slewed! {
            $(#[$meta])*
            $vis struct $name {
                $(
                    $(#[$fmeta])*
                    $kind $fvis $field: $ty,
                )*
            }
        }

        impl $name {
            /// The settings from the parameter section: a `[key]` field reads the key in the
            /// settings' unit, an `= expr` field is computed as declared.
            $vis fn from_params($p: &$pty $(, $arg: $aty)*) -> Self {
                Self {
                    $( $field: $crate::slewed!(@src $kind $p $pty [$($key)?] [$($val)?]), )*
                }
            }
        }
    };
    (@src slew $p:ident $pty:ty [$key:ident] []) => {{
        const SCALE: $crate::spec::Scale = <$pty>::scale_of(stringify!($key));
        SCALE.apply($p.$key)
    }};
    (@src snap $p:ident $pty:ty [$key:ident] []) => {{
        const _: () = assert!(
            <$pty>::scale_of(stringify!($key)).is_one(),
            "a snap field reads its key as it is"
        );
        $p.$key
    }};
    (@src $kind:ident $p:ident $pty:ty [] [$val:expr]) => {
        $val
    };
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $(
                $(#[$fmeta:meta])*
                $kind:ident $fvis:vis $field:ident : $ty:ty,
            )*
        }
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $(
                $(#[$fmeta])*
                $fvis $field: $ty,
            )*
        }

        impl $name {
            /// Moves every `slew` field a fraction `a` toward `target`'s and sets every `snap`
            /// field to `target`'s.
            pub fn slew_toward(&mut self, target: &Self, a: f64) {
                $( $crate::slewed!(@field $kind self target a $field); )*
            }
        }
    };
    (@field slew $s:ident $t:ident $a:ident $field:ident) => {
        $s.$field += $a * ($t.$field - $s.$field);
    };
    (@field snap $s:ident $t:ident $a:ident $field:ident) => {
        $s.$field = $t.$field;
    };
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
    fn ranges_read_as_the_messages_write_them() {
        let c = Checker::new("f");
        for (r, inside, outside, text) in [
            (Range::Closed(0.0, 1.0), 1.0, 1.5, "0..=1"),
            (Range::Open(0.0, 0.5), 0.25, 0.5, "0 < x < 0.5"),
            (Range::AboveTo(0.0, 2.0), 2.0, 0.0, "0 < x ≤ 2"),
            (Range::Below(0.0, 2.0), 0.0, 2.0, "0 ≤ x < 2"),
            (Range::Positive, 1e-9, 0.0, "x > 0"),
            (Range::NonNegative, 0.0, -1e-9, "x ≥ 0"),
        ] {
            assert!(c.check("k", inside, r).is_ok(), "{r}");
            assert_eq!(c.check("k", outside, r).unwrap_err().range, text);
            assert!(c.check("k", f64::INFINITY, r).is_err(), "{r}: inf");
            assert!(c.check("k", f64::NAN, r).is_err(), "{r}: NaN");
        }
        assert!(Range::Any.contains(f64::NAN));
        let e = c
            .check_because("a", 7u32, Range::Closed(1.0, 6.0), "up to b")
            .unwrap_err();
        assert_eq!(e.to_string(), "f: a = 7 outside 1..=6: up to b");
    }

    crate::params! {
        /// A test section.
        pub struct Section in "sec", ranges(p: Section) {
            /// The lower bound.
            pub lo: f64 = 1.0, "N";
            /// Above `lo`,
            /// at most 10.
            pub x: f64 = 2.0, "N", Range::Closed(p.lo, 10.0);
            pub n: u32 = 3, "", Range::Closed(1.0, 5.0);
            pub on: bool = true, "";
        }
    }

    crate::params! {
        pub struct Tuned in "tuned", ranges(p: Tuned), default(Tuned { k: 4.0 }) {
            pub k: f64, "N/m", Range::Positive;
        }
    }

    #[test]
    fn a_declared_section_checks_documents_and_defaults_from_its_declaration() {
        let d = Section::default();
        assert_eq!((d.lo, d.x, d.n, d.on), (1.0, 2.0, 3, true));
        let c = Checker::new("s.toml");
        assert!(d.check(&c, &d).is_ok());
        let bad = Section {
            x: 0.5,
            ..d.clone()
        };
        assert_eq!(
            bad.check(&c, &bad).unwrap_err().to_string(),
            "s.toml: sec.x = 0.5 outside 1..=10"
        );
        let bad = Section { n: 0, ..d.clone() };
        assert_eq!(bad.check(&c, &bad).unwrap_err().key, "sec.n");
        let docs = Section::docs(&d);
        assert_eq!(docs.len(), 4);
        assert_eq!(
            (docs[1].key, docs[1].ty, docs[1].unit, docs[1].range),
            ("sec.x", "f64", "N", Range::Closed(1.0, 10.0))
        );
        assert_eq!(docs[1].doc, "Above `lo`, at most 10.");
        assert_eq!(docs[3].range, Range::Any);
        assert_eq!(Tuned::default().k, 4.0);
        assert_eq!(Tuned::docs(&Tuned::default())[0].range, Range::Positive);
        assert!(Tuned { k: 0.0 }.check(&c, &Tuned { k: 0.0 }).is_err());
    }

    /// A whole configuration whose error is not a [`SpecError`].
    #[derive(Debug, Clone, Default, PartialEq)]
    struct Whole {
        burr: Burr,
    }

    #[derive(Debug, PartialEq)]
    enum WholeError {
        Spec(SpecError),
        Inconsistent(&'static str),
    }

    impl From<SpecError> for WholeError {
        fn from(e: SpecError) -> Self {
            WholeError::Spec(e)
        }
    }

    crate::params! {
        struct Burr in "burr", ranges(p: Whole), order(min, mean, max, at, limit, n),
            error(WholeError) {
            pub mean: f64 = 1.0, "mm", Range::Closed(p.burr.min, p.burr.max),
                because "burr.min ..= burr.max";
            pub min: f64 = 0.5, "mm", Range::NonNegative;
            pub max: f64 = 2.0, "mm", Range::Closed(p.burr.min, 5.0) => |b: &Burr, _, _| {
                if b.max == 4.0 { Err(WholeError::Inconsistent("four")) } else { Ok(()) }
            };
            pub at: [f64; 2] = [0.0, 1.0], "m", Range::Closed(-1.0, 1.0);
            pub limit: Option<u32> = None, "", Range::Closed(1.0, 9.0);
            pub n: Vec<u32> = Vec::new(), "" => |_, _, p: &Whole| match p.burr.n.first() {
                Some(0) => Err(WholeError::Inconsistent("n")),
                _ => Ok(()),
            };
        }
    }

    #[test]
    fn a_section_checks_in_its_order_with_its_reasons_hooks_arrays_and_options() {
        let c = Checker::new("w");
        let check = |b: Burr| {
            let w = Whole { burr: b };
            w.burr.check(&c, &w)
        };
        let spec = |b: Burr| match check(b) {
            Err(WholeError::Spec(e)) => e.to_string(),
            other => panic!("{other:?}"),
        };
        assert_eq!(check(Burr::default()), Ok(()));
        // The bound (min) is checked before the key it bounds (mean), though declared after.
        assert_eq!(
            spec(Burr {
                min: -1.0,
                mean: 9.0,
                ..Burr::default()
            }),
            "w: burr.min = -1 outside x ≥ 0"
        );
        assert_eq!(
            spec(Burr {
                mean: 3.0,
                ..Burr::default()
            }),
            "w: burr.mean = 3 outside 0.5..=2: burr.min ..= burr.max"
        );
        // The hook runs after its field's range, before the next field.
        assert_eq!(
            check(Burr {
                max: 4.0,
                at: [0.0, 7.0],
                ..Burr::default()
            }),
            Err(WholeError::Inconsistent("four"))
        );
        assert_eq!(
            spec(Burr {
                at: [0.0, 7.0],
                ..Burr::default()
            }),
            "w: burr.at[1] = 7 outside -1..=1"
        );
        assert_eq!(
            spec(Burr {
                limit: Some(10),
                ..Burr::default()
            }),
            "w: burr.limit = 10 outside 1..=9"
        );
        assert_eq!(
            check(Burr {
                limit: Some(9),
                n: vec![0],
                ..Burr::default()
            }),
            Err(WholeError::Inconsistent("n"))
        );
        let docs = Burr::docs(&Whole::default());
        let keys: Vec<_> = docs.iter().map(|d| d.key).collect();
        assert_eq!(
            keys,
            [
                "burr.mean",
                "burr.min",
                "burr.max",
                "burr.at",
                "burr.limit",
                "burr.n"
            ]
        );
        assert_eq!(docs[0].range, Range::Closed(0.5, 2.0));
        assert_eq!(docs[5].range, Range::Any);
    }

    crate::params! {
        required struct Needed in "needed", ranges(p: Needed) {
            pub rate_hz: f64, "Hz", Range::Positive;
            /// May be left out: 0.
            #[serde(default)]
            pub delay_ms: f64, "ms", Range::NonNegative;
            pub gains: Vec<f64>, "", Range::Closed(0.0, 1.0);
        }
    }

    crate::params! {
        required struct Pair in "pair", ranges(p: Pair) {
            pub a: f64, "";
            #[serde(default)]
            pub b: f64, "";
        }
    }

    #[test]
    fn a_required_section_needs_its_keys_and_defaults_the_marked_ones() {
        use serde::Deserialize;
        use serde::de::value::{Error, MapDeserializer};
        let read = |kv: Vec<(&'static str, f64)>| {
            Pair::deserialize(MapDeserializer::<_, Error>::new(kv.into_iter()))
        };
        assert_eq!(read(vec![("a", 2.0)]).unwrap(), Pair { a: 2.0, b: 0.0 });
        assert!(
            read(vec![("b", 2.0)])
                .unwrap_err()
                .to_string()
                .contains("missing field `a`")
        );
        assert!(read(vec![("a", 2.0), ("c", 1.0)]).is_err());
        let two = read(vec![("a", 2.0)]).unwrap();
        assert!(two.check(&Checker::new("p"), &two).is_ok());
        assert_eq!(Pair::docs(&two).len(), 2);
        let ok = Needed {
            rate_hz: 1.0,
            delay_ms: 0.0,
            gains: vec![0.5, 2.0],
        };
        let c = Checker::new("n");
        assert_eq!(
            ok.check(&c, &ok).unwrap_err().to_string(),
            "n: needed.gains[1] = 2 outside 0..=1"
        );
        assert_eq!(Needed::docs(&ok)[1].doc, "May be left out: 0.");
    }

    #[test]
    fn an_order_names_every_field_once() {
        assert!(same_names(&["a", "b"], &["b", "a"]));
        assert!(!same_names(&["a", "a"], &["a", "b"]));
        assert!(!same_names(&["a"], &["a", "b"]));
        assert!(!same_names(&["a", "c"], &["a", "b"]));
    }

    crate::slewed! {
        #[derive(Debug, Clone, Copy, PartialEq)]
        struct Gains {
            slew k: f64,
            /// Snapped.
            snap on: bool,
            slew c: f64,
        }
    }

    #[test]
    fn slewed_fields_move_and_snapped_fields_jump() {
        let mut g = Gains {
            k: 0.0,
            on: false,
            c: 4.0,
        };
        g.slew_toward(
            &Gains {
                k: 2.0,
                on: true,
                c: 0.0,
            },
            0.25,
        );
        assert_eq!(
            g,
            Gains {
                k: 0.5,
                on: true,
                c: 3.0
            }
        );
    }

    #[test]
    fn a_declared_unit_reads_in_si_with_the_loops_own_operations() {
        assert_eq!(Section::scale_of("lo"), Scale::One);
        for x in [0.1, 3.7, 60.0, 1e-7] {
            assert_eq!(
                Scale::of_unit("N/mm").apply(x).to_bits(),
                (x * 1000.0).to_bits()
            );
            for mm in ["mm", "mm/s", "mm/s²"] {
                assert_eq!(
                    Scale::of_unit(mm).apply(x).to_bits(),
                    (x / 1000.0).to_bits()
                );
            }
            let w = 2.0 * std::f64::consts::PI * x;
            assert_eq!(Scale::of_unit("Hz").apply(x).to_bits(), w.to_bits());
            assert_eq!(Scale::of_unit("N·s/m").apply(x), x);
        }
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
        assert!(
            load_named_or_file("no-such", P)
                .unwrap_err()
                .is_unknown_name()
        );
        let e = load_named_or_file("/no/such.toml", P).unwrap_err();
        assert!(!e.is_unknown_name());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
