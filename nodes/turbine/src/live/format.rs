//! Message values, and how ros2 prints them: `ros2 topic echo`'s YAML (PyYAML's scalars) and
//! `--csv`.

use serde::Serialize;

// --------------------------------------------------------------------------------------------
// Message values, and how ros2 prints them

/// A message as a tree of values, fields in definition order (serde's order, which is the
/// CDR order), floats kept as they are (NaN included).
#[derive(Clone, Debug, PartialEq)]
pub enum Field {
    /// `bool`.
    Bool(bool),
    /// Any integer type.
    Int(i128),
    /// `float32` / `float64`.
    Float(f64),
    /// `string`.
    Str(String),
    /// Arrays and sequences.
    Seq(Vec<Field>),
    /// A nested message.
    Struct(Vec<(String, Field)>),
}

/// Why a value has no [`Field`] form.
#[derive(Debug)]
pub struct FieldError(String);

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for FieldError {}

impl serde::ser::Error for FieldError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        FieldError(msg.to_string())
    }
}

/// The value tree of any serializable message.
pub fn to_field<T: Serialize + ?Sized>(value: &T) -> Result<Field, FieldError> {
    value.serialize(FieldSerializer)
}

struct FieldSerializer;

/// Collects the elements of a sequence, tuple or struct.
struct Collect {
    names: Option<Vec<String>>,
    values: Vec<Field>,
    pending_key: Option<String>,
}

impl Collect {
    fn seq(len: Option<usize>) -> Self {
        Collect {
            names: None,
            values: Vec::with_capacity(len.unwrap_or(0)),
            pending_key: None,
        }
    }
    fn fields(len: usize) -> Self {
        Collect {
            names: Some(Vec::with_capacity(len)),
            values: Vec::with_capacity(len),
            pending_key: None,
        }
    }
    /// Adds an element: its value tree and, where this collects named fields, its `name`.
    fn push<T: Serialize + ?Sized>(
        &mut self,
        name: Option<String>,
        v: &T,
    ) -> Result<(), FieldError> {
        if let (Some(names), Some(name)) = (&mut self.names, name) {
            names.push(name);
        }
        self.values.push(to_field(v)?);
        Ok(())
    }
    fn done(self) -> Field {
        match self.names {
            Some(names) => Field::Struct(names.into_iter().zip(self.values).collect()),
            None => Field::Seq(self.values),
        }
    }
}

macro_rules! ints {
    ($($f:ident: $t:ty),*) => {
        $(fn $f(self, v: $t) -> Result<Field, FieldError> {
            Ok(Field::Int(i128::from(v)))
        })*
    };
}

impl serde::Serializer for FieldSerializer {
    type Ok = Field;
    type Error = FieldError;
    type SerializeSeq = Collect;
    type SerializeTuple = Collect;
    type SerializeTupleStruct = Collect;
    type SerializeTupleVariant = Collect;
    type SerializeMap = Collect;
    type SerializeStruct = Collect;
    type SerializeStructVariant = Collect;

    fn serialize_bool(self, v: bool) -> Result<Field, FieldError> {
        Ok(Field::Bool(v))
    }
    ints!(serialize_i8: i8, serialize_i16: i16, serialize_i32: i32, serialize_i64: i64,
        serialize_u8: u8, serialize_u16: u16, serialize_u32: u32, serialize_u64: u64);
    fn serialize_f32(self, v: f32) -> Result<Field, FieldError> {
        Ok(Field::Float(f64::from(v)))
    }
    fn serialize_f64(self, v: f64) -> Result<Field, FieldError> {
        Ok(Field::Float(v))
    }
    fn serialize_char(self, v: char) -> Result<Field, FieldError> {
        Ok(Field::Str(v.to_string()))
    }
    fn serialize_str(self, v: &str) -> Result<Field, FieldError> {
        Ok(Field::Str(v.to_string()))
    }
    fn serialize_bytes(self, v: &[u8]) -> Result<Field, FieldError> {
        Ok(Field::Seq(
            v.iter().map(|b| Field::Int(i128::from(*b))).collect(),
        ))
    }
    fn serialize_none(self) -> Result<Field, FieldError> {
        Ok(Field::Seq(Vec::new()))
    }
    fn serialize_some<T: Serialize + ?Sized>(self, v: &T) -> Result<Field, FieldError> {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Result<Field, FieldError> {
        Ok(Field::Struct(Vec::new()))
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<Field, FieldError> {
        Ok(Field::Struct(Vec::new()))
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
    ) -> Result<Field, FieldError> {
        Ok(Field::Str(variant.to_string()))
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<Field, FieldError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        v: &T,
    ) -> Result<Field, FieldError> {
        v.serialize(self)
    }
    fn serialize_seq(self, len: Option<usize>) -> Result<Collect, FieldError> {
        Ok(Collect::seq(len))
    }
    fn serialize_tuple(self, len: usize) -> Result<Collect, FieldError> {
        Ok(Collect::seq(Some(len)))
    }
    fn serialize_tuple_struct(self, _: &'static str, len: usize) -> Result<Collect, FieldError> {
        Ok(Collect::seq(Some(len)))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        len: usize,
    ) -> Result<Collect, FieldError> {
        Ok(Collect::seq(Some(len)))
    }
    fn serialize_map(self, len: Option<usize>) -> Result<Collect, FieldError> {
        Ok(Collect::fields(len.unwrap_or(0)))
    }
    fn serialize_struct(self, _: &'static str, len: usize) -> Result<Collect, FieldError> {
        Ok(Collect::fields(len))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        len: usize,
    ) -> Result<Collect, FieldError> {
        Ok(Collect::fields(len))
    }
}

/// `impl serde::ser::$trait for Collect`, its elements (`$method`) pushed unnamed.
macro_rules! collect_elements {
    ($($trait:ident::$method:ident),*) => {$(
        impl serde::ser::$trait for Collect {
            type Ok = Field;
            type Error = FieldError;
            fn $method<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), FieldError> {
                self.push(None, v)
            }
            fn end(self) -> Result<Field, FieldError> {
                Ok(self.done())
            }
        }
    )*};
}

collect_elements!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
    SerializeTupleVariant::serialize_field
);

/// `impl serde::ser::$trait for Collect`, its fields pushed under their names.
macro_rules! collect_fields {
    ($($trait:ident),*) => {$(
        impl serde::ser::$trait for Collect {
            type Ok = Field;
            type Error = FieldError;
            fn serialize_field<T: Serialize + ?Sized>(
                &mut self,
                name: &'static str,
                v: &T,
            ) -> Result<(), FieldError> {
                self.push(Some(name.to_string()), v)
            }
            fn end(self) -> Result<Field, FieldError> {
                Ok(self.done())
            }
        }
    )*};
}

collect_fields!(SerializeStruct, SerializeStructVariant);

impl serde::ser::SerializeMap for Collect {
    type Ok = Field;
    type Error = FieldError;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, k: &T) -> Result<(), FieldError> {
        self.pending_key = Some(match to_field(k)? {
            Field::Str(s) => s,
            Field::Int(i) => i.to_string(),
            other => format!("{other:?}"),
        });
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), FieldError> {
        let key = self.pending_key.take().unwrap_or_default();
        self.push(Some(key), v)
    }
    fn end(self) -> Result<Field, FieldError> {
        Ok(self.done())
    }
}

/// Python's `repr(float)` (what `ros2 topic echo --csv` prints): the shortest digits that read
/// back the same, fixed notation for exponents −4 … 15 (with `.0` if integral), else
/// `d.ddde±XX`; `nan`, `inf`, `-inf`.
pub fn python_float(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.into();
    }
    if x == 0.0 {
        return if x.is_sign_negative() { "-0.0" } else { "0.0" }.into();
    }
    // Rust's `{:e}` gives the shortest round-trip digits: `-1.2345e-5`, `5e0`.
    let s = format!("{:e}", x.abs());
    let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let digits: String = mantissa.chars().filter(char::is_ascii_digit).collect();
    let sign = if x < 0.0 { "-" } else { "" };
    if (-4..16).contains(&exp) {
        if exp >= 0 {
            let int_len = exp as usize + 1;
            if digits.len() <= int_len {
                format!("{sign}{digits}{}.0", "0".repeat(int_len - digits.len()))
            } else {
                format!("{sign}{}.{}", &digits[..int_len], &digits[int_len..])
            }
        } else {
            format!("{sign}0.{}{digits}", "0".repeat((-exp - 1) as usize))
        }
    } else {
        let m = if digits.len() == 1 {
            digits
        } else {
            format!("{}.{}", &digits[..1], &digits[1..])
        };
        format!(
            "{sign}{m}e{}{:02}",
            if exp < 0 { '-' } else { '+' },
            exp.abs()
        )
    }
}

/// A float as PyYAML writes it (ros2 topic echo's YAML): Python's repr, `.0` added before an
/// exponent without a point (`1.0e-05`), `.nan`, `.inf`, `-.inf`.
pub fn yaml_float(x: f64) -> String {
    if x.is_nan() {
        return ".nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { ".inf" } else { "-.inf" }.into();
    }
    let r = python_float(x);
    if !r.contains('.') && r.contains('e') {
        r.replacen('e', ".0e", 1)
    } else {
        r
    }
}

/// Whether PyYAML would read `s`, unquoted, as something other than a string (YAML 1.1 bool,
/// null, int, float, timestamp, merge, value); conservative: numeric-looking text counts.
fn resolves_to_non_string(s: &str) -> bool {
    const WORDS: &[&str] = &[
        "yes", "Yes", "YES", "no", "No", "NO", "true", "True", "TRUE", "false", "False", "FALSE",
        "on", "On", "ON", "off", "Off", "OFF", "y", "Y", "n", "N", "null", "Null", "NULL", "~",
        "=", "<<", ".inf", ".Inf", ".INF", "-.inf", "+.inf", ".nan", ".NaN", ".NAN",
    ];
    if WORDS.contains(&s) {
        return true;
    }
    let body = s.strip_prefix(['+', '-']).unwrap_or(s);
    let starts_numeric = body.starts_with(|c: char| c.is_ascii_digit())
        || (body.starts_with('.') && body[1..].starts_with(|c: char| c.is_ascii_digit()));
    starts_numeric
        && body
            .chars()
            .all(|c| c.is_ascii_hexdigit() || "xXoO_.:+-eE TtZz".contains(c))
}

/// A string as PyYAML writes it: plain when unambiguous, else single-quoted (`''` for `'`), or
/// double-quoted with escapes when it holds control characters.
pub fn yaml_string(s: &str) -> String {
    if s.chars().any(|c| c.is_control()) {
        return serde_json::to_string(s).unwrap_or_else(|_| format!("{s:?}"));
    }
    let plain = !s.is_empty()
        && !s.starts_with(|c: char| "-?:,[]{}#&*!|>'\"%@` ".contains(c))
        && !s.ends_with([' ', ':'])
        && !s.contains(": ")
        && !s.contains(" #")
        && !resolves_to_non_string(s);
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "''"))
    }
}

fn yaml_scalar(v: &Field) -> Option<String> {
    Some(match v {
        Field::Bool(b) => b.to_string(),
        Field::Int(i) => i.to_string(),
        Field::Float(x) => yaml_float(*x),
        Field::Str(s) => yaml_string(s),
        Field::Seq(items) if items.is_empty() => "[]".into(),
        Field::Struct(fields) if fields.is_empty() => "{}".into(),
        _ => return None,
    })
}

/// Replaces the first `indent` spaces of `block` by `prefix` (a `- ` item marker).
fn with_item_marker(block: String, indent: usize, prefix: &str) -> String {
    format!("{prefix}{}", &block[indent..])
}

fn yaml_mapping(fields: &[(String, Field)], indent: usize, out: &mut String) {
    let pad = " ".repeat(indent);
    for (k, v) in fields {
        match yaml_scalar(v) {
            Some(s) => out.push_str(&format!("{pad}{k}: {s}\n")),
            None => {
                out.push_str(&format!("{pad}{k}:\n"));
                match v {
                    Field::Struct(f) => yaml_mapping(f, indent + 2, out),
                    // PyYAML's block sequences are not indented under their key.
                    Field::Seq(items) => yaml_sequence(items, indent, out),
                    _ => unreachable!("scalars are handled above"),
                }
            }
        }
    }
}

fn yaml_sequence(items: &[Field], indent: usize, out: &mut String) {
    let pad = " ".repeat(indent);
    for item in items {
        match yaml_scalar(item) {
            Some(s) => out.push_str(&format!("{pad}- {s}\n")),
            None => {
                let mut block = String::new();
                match item {
                    Field::Struct(f) => yaml_mapping(f, indent + 2, &mut block),
                    Field::Seq(inner) => yaml_sequence(inner, indent + 2, &mut block),
                    _ => unreachable!("scalars are handled above"),
                }
                out.push_str(&with_item_marker(block, indent + 2, &format!("{pad}- ")));
            }
        }
    }
}

/// One message as `ros2 topic echo` prints it (before its `---` line): a block mapping, nested
/// messages indented by two spaces, arrays as `- item` lines at their key's indentation.
pub fn yaml_document(v: &Field) -> String {
    let mut out = String::new();
    match v {
        Field::Struct(fields) => yaml_mapping(fields, 0, &mut out),
        Field::Seq(items) => yaml_sequence(items, 0, &mut out),
        scalar => {
            out.push_str(&yaml_scalar(scalar).unwrap_or_default());
            out.push('\n');
        }
    }
    out
}

fn csv_values(v: &Field, out: &mut Vec<String>) {
    match v {
        Field::Bool(b) => out.push(if *b { "True" } else { "False" }.into()),
        Field::Int(i) => out.push(i.to_string()),
        Field::Float(x) => out.push(python_float(*x)),
        Field::Str(s) => out.push(s.clone()),
        Field::Seq(items) => items.iter().for_each(|i| csv_values(i, out)),
        Field::Struct(fields) => fields.iter().for_each(|(_, f)| csv_values(f, out)),
    }
}

/// One message as `ros2 topic echo --csv` prints it: every value in definition order, nested
/// messages and arrays flattened, Python's `str()` of each (`True`, `nan`), comma-separated.
pub fn csv_line(v: &Field) -> String {
    let mut out = Vec::new();
    csv_values(v, &mut out);
    out.join(",")
}

fn csv_names(v: &Field, prefix: &str, out: &mut Vec<String>) {
    match v {
        Field::Seq(items) => {
            for (i, item) in items.iter().enumerate() {
                csv_names(item, &format!("{prefix}[{i}]"), out);
            }
        }
        Field::Struct(fields) => {
            for (k, f) in fields {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                csv_names(f, &name, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

/// The column names of [`csv_line`]: `header.stamp.sec`, …, `energy_by_regime[0]`, ….
pub fn csv_header(v: &Field) -> String {
    let mut out = Vec::new();
    csv_names(v, "", &mut out);
    out.join(",")
}

#[cfg(test)]
mod tests {
    use super::*;
    use turbine_interfaces as msg;

    #[test]
    fn floats_print_as_python_and_pyyaml_do() {
        for (x, py) in [
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (1.0, "1.0"),
            (5.3, "5.3"),
            (-2.5, "-2.5"),
            (0.1, "0.1"),
            (0.0001, "0.0001"),
            (0.00001, "1e-05"),
            (1.5e-7, "1.5e-07"),
            (123456.789, "123456.789"),
            (1e15, "1000000000000000.0"),
            (1e16, "1e+16"),
            (1.2345678901234566e17, "1.2345678901234566e+17"),
            (2_000_000.0, "2000000.0"),
            (0.1 + 0.2, "0.30000000000000004"),
            (f64::NAN, "nan"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
        ] {
            assert_eq!(python_float(x), py, "{x:?}");
        }
        assert_eq!(yaml_float(1e-5), "1.0e-05");
        assert_eq!(yaml_float(1e16), "1.0e+16");
        assert_eq!(yaml_float(1.5e-7), "1.5e-07");
        assert_eq!(yaml_float(f64::NAN), ".nan");
        assert_eq!(yaml_float(f64::INFINITY), ".inf");
        assert_eq!(yaml_float(f64::NEG_INFINITY), "-.inf");
        assert_eq!(yaml_float(600.0), "600.0");
    }

    #[test]
    fn strings_are_quoted_only_when_pyyaml_would() {
        assert_eq!(yaml_string(""), "''");
        assert_eq!(yaml_string("/gamma_0_9"), "/gamma_0_9");
        assert_eq!(yaml_string("wind sample"), "wind sample");
        assert_eq!(yaml_string("true"), "'true'");
        assert_eq!(yaml_string("1.5"), "'1.5'");
        assert_eq!(yaml_string("2014-01-01"), "'2014-01-01'");
        assert_eq!(yaml_string("it's"), "it's");
        assert_eq!(yaml_string("'x'"), "'''x'''");
        assert_eq!(yaml_string("a: b"), "'a: b'");
        assert_eq!(yaml_string("- x"), "'- x'");
        assert_eq!(yaml_string("line\nbreak"), "\"line\\nbreak\"");
    }

    fn energy_report() -> msg::EnergyReport {
        msg::EnergyReport {
            header: msg::Header::at(1388534400.5),
            turbine: "/gamma_0_9".into(),
            gamma: f64::NAN,
            samples_accounted: 3,
            samples_total: 10,
            energy_by_regime: [0.0, 1.5, 1e-5, 2.0],
            energy: 3.50001,
            earnings: 0.28,
        }
    }

    #[test]
    fn messages_print_as_ros2_topic_echo_does() {
        let v = to_field(&energy_report()).unwrap();
        assert_eq!(
            yaml_document(&v),
            "header:\n  stamp:\n    sec: 1388534400\n    nanosec: 500000000\n  frame_id: ''\n\
             turbine: /gamma_0_9\ngamma: .nan\nsamples_accounted: 3\nsamples_total: 10\n\
             energy_by_regime:\n- 0.0\n- 1.5\n- 1.0e-05\n- 2.0\nenergy: 3.50001\nearnings: 0.28\n"
        );
        assert_eq!(
            csv_line(&v),
            "1388534400,500000000,,/gamma_0_9,nan,3,10,0.0,1.5,1e-05,2.0,3.50001,0.28"
        );
        assert_eq!(
            csv_header(&v),
            "header.stamp.sec,header.stamp.nanosec,header.frame_id,turbine,gamma,\
             samples_accounted,samples_total,energy_by_regime[0],energy_by_regime[1],\
             energy_by_regime[2],energy_by_regime[3],energy,earnings"
        );
        let w = to_field(&msg::WindSample {
            valid: true,
            ..Default::default()
        })
        .unwrap();
        assert!(csv_line(&w).contains(",True,"));
        assert!(yaml_document(&w).contains("\nvalid: true\n"));
    }

    #[test]
    fn nested_sequences_get_item_markers() {
        let v = Field::Struct(vec![
            (
                "points".into(),
                Field::Seq(vec![
                    Field::Struct(vec![
                        ("x".into(), Field::Float(1.0)),
                        (
                            "inner".into(),
                            Field::Struct(vec![("y".into(), Field::Int(2))]),
                        ),
                    ]),
                    Field::Struct(vec![("x".into(), Field::Float(3.0))]),
                ]),
            ),
            ("empty".into(), Field::Seq(vec![])),
            (
                "matrix".into(),
                Field::Seq(vec![Field::Seq(vec![Field::Int(1), Field::Int(2)])]),
            ),
        ]);
        assert_eq!(
            yaml_document(&v),
            "points:\n- x: 1.0\n  inner:\n    y: 2\n- x: 3.0\nempty: []\nmatrix:\n- - 1\n  - 2\n"
        );
    }
}
