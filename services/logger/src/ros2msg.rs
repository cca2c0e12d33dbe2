//! The ROS 2 message definition (`ros2msg`) of a sample type, read off its serde form: the
//! schema of the log's CDR channels, which Foxglove, Lichtblick and the `mcap` tools decode
//! without plugins. Reading it off serde (rather than writing it by hand beside each type) keeps
//! the definition and the encoding, also serde's, from ever disagreeing.
//!
//! Samples are flat `#[repr(C)]` structs of numbers, fixed arrays of numbers and nested
//! structs (the header); anything else (strings, sequences, enums) has no place in a sample and
//! is refused.

use serde::Serialize;
use serde::ser::{self, Impossible};

/// The `ros2msg` package name of skyloop's types: `skyloop/msg/VehicleState`.
pub const PACKAGE: &str = "skyloop";

/// The schema name of a top-level type (`skyloop/msg/VehicleState`).
pub fn schema_name(type_name: &str) -> String {
    format!("{PACKAGE}/msg/{type_name}")
}

/// Appends `sample`'s CDR encoding (little-endian, with its encapsulation header) to `buf`.
pub fn encode<T: Serialize>(buf: &mut Vec<u8>, sample: &T) -> Result<(), cdr::Error> {
    cdr::serialize_into::<_, _, _, cdr::CdrLe>(buf, sample, cdr::Infinite)
}

/// Decodes a sample [`encode`] wrote.
pub fn decode<T: serde::de::DeserializeOwned>(data: &[u8]) -> Result<T, cdr::Error> {
    cdr::deserialize(data)
}

/// A type as the definition names it.
#[derive(Debug, Clone, PartialEq)]
enum Ty {
    Primitive(&'static str),
    Array(Box<Ty>, usize),
    Struct(&'static str, Vec<(&'static str, Ty)>),
}

impl Ty {
    /// The field type as a `.msg` line writes it.
    fn spelled(&self) -> String {
        match self {
            Self::Primitive(p) => (*p).to_string(),
            Self::Array(item, n) => format!("{}[{n}]", item.spelled()),
            Self::Struct(name, _) => format!("{PACKAGE}/{name}"),
        }
    }

    /// The nested structs, depth first, each once.
    fn nested<'a>(&'a self, out: &mut Vec<&'a Ty>) {
        match self {
            Self::Primitive(_) => {}
            Self::Array(item, _) => item.nested(out),
            Self::Struct(..) => {
                if !out.contains(&self) {
                    out.push(self);
                }
                if let Self::Struct(_, fields) = self {
                    for (_, t) in fields {
                        t.nested(out);
                    }
                }
            }
        }
    }

    /// ROS 2's rules for a message's names (its `rosidl` parser, which rosbags and Foxglove's
    /// readers follow): a type is `[A-Z][A-Za-z0-9]*`; a field is lower case, letters, digits
    /// and single underscores, a letter first and no underscore last. A definition that breaks
    /// them is one no ROS 2 tool reads, so it is refused here rather than written.
    fn check_names(&self) -> Result<(), Unsupported> {
        let Self::Struct(name, fields) = self else {
            return Ok(());
        };
        let mut chars = name.chars();
        if !(chars.next().is_some_and(|c| c.is_ascii_uppercase())
            && chars.all(|c| c.is_ascii_alphanumeric()))
        {
            return Err(Unsupported(format!(
                "type name `{name}` is not a ROS 2 type name ([A-Z][A-Za-z0-9]*)"
            )));
        }
        for (field, _) in fields {
            let legal = field.starts_with(|c: char| c.is_ascii_lowercase())
                && field
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
                && !field.contains("__")
                && !field.ends_with('_');
            if !legal {
                return Err(Unsupported(format!(
                    "field `{name}.{field}` is not a ROS 2 field name (a lower-case letter first, then lower-case letters, digits and single underscores, none last)"
                )));
            }
        }
        Ok(())
    }

    fn lines(&self) -> String {
        match self {
            Self::Struct(_, fields) => fields
                .iter()
                .map(|(name, t)| format!("{} {name}\n", t.spelled()))
                .collect(),
            _ => String::new(),
        }
    }
}

/// The type's name (`VehicleState`) and its `ros2msg` definition, nested types appended as
/// ROS 2 concatenates them (a line of `=`, then `MSG: skyloop/Header`, then its fields).
pub fn definition<T: Serialize + Default>() -> Result<(&'static str, String), Unsupported> {
    let ty = T::default().serialize(Recorder)?;
    let Ty::Struct(name, _) = &ty else {
        return Err(Unsupported("a sample must be a struct".into()));
    };
    let mut nested = Vec::new();
    ty.nested(&mut nested);
    for t in &nested {
        t.check_names()?;
    }
    let mut text = ty.lines();
    for t in nested.iter().skip(1) {
        text.push_str(&"=".repeat(80));
        text.push('\n');
        text.push_str(&format!("MSG: {}\n", t.spelled()));
        text.push_str(&t.lines());
    }
    Ok((name, text))
}

/// A field serde gives that a ROS 2 definition of a sample cannot say.
#[derive(Debug, thiserror::Error)]
#[error("no ros2msg definition: {0}")]
pub struct Unsupported(String);

impl ser::Error for Unsupported {
    fn custom<M: std::fmt::Display>(msg: M) -> Self {
        Self(msg.to_string())
    }
}

/// A serde serializer that records types instead of values.
struct Recorder;

struct Fields(&'static str, Vec<(&'static str, Ty)>);
struct Items(Vec<Ty>);

macro_rules! primitives {
    ($($method:ident: $t:ty => $name:literal),* $(,)?) => {
        $(fn $method(self, _: $t) -> Result<Ty, Unsupported> {
            Ok(Ty::Primitive($name))
        })*
    };
}

macro_rules! refused {
    ($($method:ident($($arg:ty),*) -> $ok:ty),* $(,)?) => {
        $(fn $method(self, $(_: $arg),*) -> Result<$ok, Unsupported> {
            Err(Unsupported(concat!("serde's ", stringify!($method), " has no place in a sample").into()))
        })*
    };
}

impl ser::Serializer for Recorder {
    type Ok = Ty;
    type Error = Unsupported;
    type SerializeSeq = Impossible<Ty, Unsupported>;
    type SerializeTuple = Items;
    type SerializeTupleStruct = Impossible<Ty, Unsupported>;
    type SerializeTupleVariant = Impossible<Ty, Unsupported>;
    type SerializeMap = Impossible<Ty, Unsupported>;
    type SerializeStruct = Fields;
    type SerializeStructVariant = Impossible<Ty, Unsupported>;

    primitives! {
        serialize_bool: bool => "bool",
        serialize_i8: i8 => "int8",
        serialize_i16: i16 => "int16",
        serialize_i32: i32 => "int32",
        serialize_i64: i64 => "int64",
        serialize_u8: u8 => "uint8",
        serialize_u16: u16 => "uint16",
        serialize_u32: u32 => "uint32",
        serialize_u64: u64 => "uint64",
        serialize_f32: f32 => "float32",
        serialize_f64: f64 => "float64",
    }

    refused! {
        serialize_char(char) -> Ty,
        serialize_str(&str) -> Ty,
        serialize_bytes(&[u8]) -> Ty,
        serialize_none() -> Ty,
        serialize_unit() -> Ty,
        serialize_unit_struct(&'static str) -> Ty,
        serialize_unit_variant(&'static str, u32, &'static str) -> Ty,
        serialize_seq(Option<usize>) -> Self::SerializeSeq,
        serialize_tuple_struct(&'static str, usize) -> Self::SerializeTupleStruct,
        serialize_tuple_variant(&'static str, u32, &'static str, usize) -> Self::SerializeTupleVariant,
        serialize_map(Option<usize>) -> Self::SerializeMap,
        serialize_struct_variant(&'static str, u32, &'static str, usize) -> Self::SerializeStructVariant,
    }

    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<Ty, Unsupported> {
        Err(Unsupported("an Option has no place in a sample".into()))
    }

    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<Ty, Unsupported> {
        value.serialize(self)
    }

    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<Ty, Unsupported> {
        Err(Unsupported("an enum has no place in a sample".into()))
    }

    fn serialize_tuple(self, len: usize) -> Result<Items, Unsupported> {
        Ok(Items(Vec::with_capacity(len)))
    }

    fn serialize_struct(self, name: &'static str, len: usize) -> Result<Fields, Unsupported> {
        Ok(Fields(name, Vec::with_capacity(len)))
    }
}

impl ser::SerializeTuple for Items {
    type Ok = Ty;
    type Error = Unsupported;

    fn serialize_element<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), Unsupported> {
        self.0.push(value.serialize(Recorder)?);
        Ok(())
    }

    fn end(self) -> Result<Ty, Unsupported> {
        let n = self.0.len();
        let mut items = self.0.into_iter();
        let first = items
            .next()
            .ok_or_else(|| Unsupported("an empty array says no element type".into()))?;
        if items.any(|t| t != first) {
            return Err(Unsupported("an array of mixed types".into()));
        }
        Ok(Ty::Array(Box::new(first), n))
    }
}

impl ser::SerializeStruct for Fields {
    type Ok = Ty;
    type Error = Unsupported;

    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), Unsupported> {
        self.1.push((key, value.serialize(Recorder)?));
        Ok(())
    }

    fn end(self) -> Result<Ty, Unsupported> {
        Ok(Ty::Struct(self.0, self.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skyloop_types::{ControllerStatus, VehicleState};

    #[test]
    fn a_state_is_defined_field_by_field_with_its_header_appended() {
        let (name, text) = definition::<VehicleState>().unwrap();
        assert_eq!(name, "VehicleState");
        let header = format!(
            "{}\nMSG: skyloop/Header\nuint64 seq\nuint64 t_sim_ns\nuint64 t_pub_ns\nuint32 source\nuint32 flags\n",
            "=".repeat(80)
        );
        let want = format!(
            "skyloop/Header header\nfloat64[3] p\nfloat64[3] v\nfloat64[4] q\nfloat64[3] omega\n{header}"
        );
        assert_eq!(text, want);
    }

    #[test]
    fn the_definition_lists_every_serde_field() {
        let (_, text) = definition::<ControllerStatus>().unwrap();
        let json = serde_json::to_value(ControllerStatus::default()).unwrap();
        let top: Vec<&str> = text
            .lines()
            .take_while(|l| !l.starts_with('='))
            .map(|l| l.split_once(' ').unwrap().1)
            .collect();
        let mut fields: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        let mut top = top.clone();
        top.sort_unstable();
        fields.sort_unstable();
        assert_eq!(top, fields);
    }

    #[test]
    fn what_a_sample_cannot_hold_is_refused() {
        #[derive(Serialize, Default)]
        struct Named {
            name: String,
        }
        assert!(definition::<Named>().is_err());
        #[derive(Serialize, Default)]
        struct Listed {
            xs: Vec<f64>,
        }
        assert!(definition::<Listed>().is_err());
    }

    #[test]
    fn names_that_ros_2_refuses_are_refused() {
        #[derive(Serialize, Default)]
        struct Padded {
            _pad: u32,
        }
        let e = definition::<Padded>().unwrap_err().to_string();
        assert!(e.contains("`Padded._pad`"), "{e}");
        #[derive(Serialize, Default)]
        #[allow(non_snake_case)]
        struct Shouting {
            Loud: u32,
        }
        assert!(definition::<Shouting>().is_err());
        #[derive(Serialize, Default)]
        #[allow(non_snake_case)]
        struct Doubled {
            a__b: u32,
        }
        assert!(definition::<Doubled>().is_err());
        #[derive(Serialize, Default)]
        struct Fine {
            rotor_thrust_2: u32,
        }
        assert!(definition::<Fine>().is_ok());
    }
}
