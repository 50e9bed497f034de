//! A claim's evidence serialised with every list cut to its first `k` items as it is written, so
//! a certificate of a million-state model never builds the lists it does not show.
//!
//! [`Cuts::at`] gives the same JSON as serialising in full and then cutting every list (the
//! reference, `cut_lists` in the tests, which a property checks it against), without building
//! the items past the `k`-th: a list of 10⁶ values costs `k` values and a count. Counterexample
//! trajectories ([`crate::theory::Trajectory`]) are kept whole.

use serde::Serialize;
use serde::ser;
use serde_json::{Error, Map, Value, json};
use std::cell::RefCell;
use std::io::{self, Write};

/// A field of a claim's evidence kept back to be written straight to the output
/// ([`Cuts::deferring`]): its top-level key (`""` for the whole evidence) and its writer.
pub(super) type Deferred<'a> = (String, Box<dyn Fn(&mut dyn Write) -> io::Result<()> + 'a>);

/// How a claim's evidence is built: its lists cut to `k` items, whole, or deferred.
enum Mode {
    Cut(usize),
    Whole,
    Defer,
}

/// The cuts made in one claim's evidence, by path (`reachable`, `blocking[0].reasons`), each as
/// `{"shown": k, "total": n}`; or, when deferring, the fields left to be written in full.
pub(super) struct Cuts<'a> {
    mode: Mode,
    cut: RefCell<Map<String, Value>>,
    deferred: RefCell<Vec<Deferred<'a>>>,
}

impl<'a> Cuts<'a> {
    /// Every list cut to its first `limit` items; `None` keeps every list whole.
    pub fn new(limit: Option<usize>) -> Cuts<'a> {
        Cuts::with(match limit {
            Some(k) => Mode::Cut(k),
            None => Mode::Whole,
        })
    }

    /// Nothing built: every field is kept back (as `null` in the evidence) with a writer that
    /// serialises it in full, for a certificate written as it is serialised.
    pub fn deferring() -> Cuts<'a> {
        Cuts::with(Mode::Defer)
    }

    fn with(mode: Mode) -> Cuts<'a> {
        Cuts {
            mode,
            cut: RefCell::new(Map::new()),
            deferred: RefCell::new(Vec::new()),
        }
    }

    /// `v` as JSON, to be placed at the top-level key `path` of the evidence (`""` for the
    /// evidence itself), with its lists cut; the cuts are recorded under their full paths.
    pub fn at<T: Serialize + ?Sized>(&self, path: &str, v: &'a T) -> Value {
        if let Mode::Defer = self.mode {
            self.defer(path, move |w| serde_json::to_writer_pretty(w, v));
            return Value::Null;
        }
        self.value(path, v)
    }

    /// [`Cuts::at`] for a value the claim computed itself.
    pub fn own<T: Serialize + 'a>(&self, path: &str, v: T) -> Value {
        if let Mode::Defer = self.mode {
            self.defer(path, move |w| serde_json::to_writer_pretty(w, &v));
            return Value::Null;
        }
        self.value(path, &v)
    }

    fn defer(&self, path: &str, write: impl Fn(&mut dyn Write) -> serde_json::Result<()> + 'a) {
        self.deferred.borrow_mut().push((
            path.to_string(),
            Box::new(move |w| write(w).map_err(io::Error::other)),
        ));
    }

    fn value<T: Serialize + ?Sized>(&self, path: &str, v: &T) -> Value {
        match self.mode {
            Mode::Cut(k) => v
                .serialize(Ser {
                    cut: &self.cut,
                    k,
                    path: path.to_string(),
                    whole: false,
                })
                .unwrap_or(Value::Null),
            _ => serde_json::to_value(v).unwrap_or(Value::Null),
        }
    }

    /// Records the cuts under the evidence's `truncated` key, when there are any.
    pub fn finish(self, evidence: &mut Value) {
        let cut = self.cut.into_inner();
        if !cut.is_empty()
            && let Value::Object(map) = evidence
        {
            map.insert("truncated".into(), Value::Object(cut));
        }
    }

    /// The fields kept back by a deferring build.
    pub fn into_deferred(self) -> Vec<Deferred<'a>> {
        self.deferred.into_inner()
    }
}

fn field_path(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// A map key as JSON writes it: strings as they are, numbers and booleans in their text form.
fn key_string<T: Serialize + ?Sized>(key: &T) -> Result<String, Error> {
    match serde_json::to_value(key)? {
        Value::String(s) => Ok(s),
        Value::Number(n) => Ok(n.to_string()),
        Value::Bool(b) => Ok(b.to_string()),
        _ => Err(ser::Error::custom("a map key must be a string")),
    }
}

/// The serialiser of one value at `path`; `whole` inside a trajectory.
struct Ser<'a> {
    cut: &'a RefCell<Map<String, Value>>,
    k: usize,
    path: String,
    whole: bool,
}

impl<'a> Ser<'a> {
    fn child(&self, path: String) -> Ser<'a> {
        Ser {
            cut: self.cut,
            k: self.k,
            path,
            whole: self.whole,
        }
    }
    fn seq(self) -> Seq<'a> {
        Seq {
            ser: self,
            items: Vec::new(),
            total: 0,
        }
    }
    fn obj(self, whole: bool) -> Obj<'a> {
        let whole = self.whole || whole;
        Obj {
            ser: Ser { whole, ..self },
            map: Map::new(),
            key: None,
        }
    }
}

/// Leaves go to serde_json's own value serialiser.
macro_rules! leaf {
    ($($f:ident($t:ty)),* $(,)?) => {$(
        fn $f(self, v: $t) -> Result<Value, Error> {
            serde_json::value::Serializer.$f(v)
        }
    )*};
}

impl<'a> ser::Serializer for Ser<'a> {
    type Ok = Value;
    type Error = Error;
    type SerializeSeq = Seq<'a>;
    type SerializeTuple = Seq<'a>;
    type SerializeTupleStruct = Seq<'a>;
    type SerializeTupleVariant = Variant<Seq<'a>>;
    type SerializeMap = Obj<'a>;
    type SerializeStruct = Obj<'a>;
    type SerializeStructVariant = Variant<Obj<'a>>;

    leaf!(
        serialize_bool(bool),
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_i128(i128),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_u128(u128),
        serialize_f32(f32),
        serialize_f64(f64),
        serialize_char(char),
        serialize_str(&str),
        serialize_unit_struct(&'static str),
    );

    fn serialize_bytes(self, v: &[u8]) -> Result<Value, Error> {
        use ser::SerializeSeq;
        let mut seq = self.seq();
        for b in v {
            seq.serialize_element(b)?;
        }
        seq.end()
    }
    fn serialize_none(self) -> Result<Value, Error> {
        Ok(Value::Null)
    }
    fn serialize_some<T: Serialize + ?Sized>(self, v: &T) -> Result<Value, Error> {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Result<Value, Error> {
        Ok(Value::Null)
    }
    fn serialize_unit_variant(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
    ) -> Result<Value, Error> {
        serde_json::value::Serializer.serialize_unit_variant(name, index, variant)
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<Value, Error> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        v: &T,
    ) -> Result<Value, Error> {
        let inner = v.serialize(self.child(field_path(&self.path, variant)))?;
        Ok(json!({ variant: inner }))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Seq<'a>, Error> {
        Ok(self.seq())
    }
    fn serialize_tuple(self, _: usize) -> Result<Seq<'a>, Error> {
        Ok(self.seq())
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Seq<'a>, Error> {
        Ok(self.seq())
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Result<Variant<Seq<'a>>, Error> {
        let inner = self.child(field_path(&self.path, variant)).seq();
        Ok(Variant { variant, inner })
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Obj<'a>, Error> {
        Ok(self.obj(false))
    }
    fn serialize_struct(self, name: &'static str, _: usize) -> Result<Obj<'a>, Error> {
        // A trajectory is a counterexample: shown in full.
        Ok(self.obj(name == "Trajectory"))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Result<Variant<Obj<'a>>, Error> {
        let inner = self.child(field_path(&self.path, variant)).obj(false);
        Ok(Variant { variant, inner })
    }
}

/// A list being written: the first `k` items are serialised, the rest only counted.
struct Seq<'a> {
    ser: Ser<'a>,
    items: Vec<Value>,
    total: usize,
}

impl Seq<'_> {
    fn push<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), Error> {
        if self.ser.whole || self.total < self.ser.k {
            let path = format!("{}[{}]", self.ser.path, self.total);
            self.items.push(v.serialize(self.ser.child(path))?);
        }
        self.total += 1;
        Ok(())
    }
    fn done(self) -> Value {
        if !self.ser.whole && self.total > self.ser.k {
            self.ser.cut.borrow_mut().insert(
                self.ser.path,
                json!({ "shown": self.ser.k, "total": self.total }),
            );
        }
        Value::Array(self.items)
    }
}

/// serde's three list traits differ only in the name of the method that adds an item.
macro_rules! list {
    ($($trait:ident::$add:ident),*) => {$(
        impl ser::$trait for Seq<'_> {
            type Ok = Value;
            type Error = Error;
            fn $add<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), Error> {
                self.push(v)
            }
            fn end(self) -> Result<Value, Error> {
                Ok(self.done())
            }
        }
    )*};
}

list!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field
);

/// An object being written, field by field.
struct Obj<'a> {
    ser: Ser<'a>,
    map: Map<String, Value>,
    key: Option<String>,
}

impl Obj<'_> {
    fn insert<T: Serialize + ?Sized>(&mut self, key: String, v: &T) -> Result<(), Error> {
        let value = v.serialize(self.ser.child(field_path(&self.ser.path, &key)))?;
        self.map.insert(key, value);
        Ok(())
    }
}

impl ser::SerializeMap for Obj<'_> {
    type Ok = Value;
    type Error = Error;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, key: &T) -> Result<(), Error> {
        self.key = Some(key_string(key)?);
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), Error> {
        let key = self
            .key
            .take()
            .ok_or_else(|| <Error as ser::Error>::custom("a map value without its key"))?;
        self.insert(key, v)
    }
    fn end(self) -> Result<Value, Error> {
        Ok(Value::Object(self.map))
    }
}

impl ser::SerializeStruct for Obj<'_> {
    type Ok = Value;
    type Error = Error;
    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), Error> {
        self.insert(key.to_string(), v)
    }
    fn end(self) -> Result<Value, Error> {
        Ok(Value::Object(self.map))
    }
}

/// An enum's tuple or struct variant: `{variant: inner}`.
struct Variant<T> {
    variant: &'static str,
    inner: T,
}

impl ser::SerializeTupleVariant for Variant<Seq<'_>> {
    type Ok = Value;
    type Error = Error;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), Error> {
        self.inner.push(v)
    }
    fn end(self) -> Result<Value, Error> {
        Ok(json!({ self.variant: self.inner.done() }))
    }
}

impl ser::SerializeStructVariant for Variant<Obj<'_>> {
    type Ok = Value;
    type Error = Error;
    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), Error> {
        self.inner.insert(key.to_string(), v)
    }
    fn end(self) -> Result<Value, Error> {
        Ok(json!({ self.variant: Value::Object(self.inner.map) }))
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::Cuts;
    use serde_json::{Map, Value, json};

    /// The reference: every list of a serialised evidence cut to its first `k` items, each cut
    /// recorded by its path; objects with `states`, `actions` and `zeta_pi` (trajectories) whole.
    pub fn cut_lists(evidence: &mut Value, k: usize) {
        fn walk(v: &mut Value, k: usize, path: &str, cut: &mut Map<String, Value>) {
            match v {
                Value::Array(items) => {
                    if items.len() > k {
                        cut.insert(path.into(), json!({ "shown": k, "total": items.len() }));
                        items.truncate(k);
                    }
                    for (i, x) in items.iter_mut().enumerate() {
                        walk(x, k, &format!("{path}[{i}]"), cut);
                    }
                }
                Value::Object(map) => {
                    if ["states", "actions", "zeta_pi"]
                        .iter()
                        .all(|f| map.contains_key(*f))
                    {
                        return;
                    }
                    for (key, x) in map.iter_mut() {
                        walk(x, k, &super::field_path(path, key), cut);
                    }
                }
                _ => {}
            }
        }
        let mut cut = Map::new();
        walk(evidence, k, "", &mut cut);
        if !cut.is_empty()
            && let Value::Object(map) = evidence
        {
            map.insert("truncated".into(), Value::Object(cut));
        }
    }

    #[derive(serde::Serialize)]
    struct Trajectory {
        states: Vec<usize>,
        actions: Vec<usize>,
        zeta_pi: Vec<f64>,
    }

    #[derive(serde::Serialize)]
    enum E {
        Tuple(Vec<u8>, u8),
        Struct { xs: Vec<u32> },
        New(Vec<u8>),
        Unit,
    }

    #[derive(serde::Serialize)]
    struct Nested {
        rows: Vec<Vec<u32>>,
        named: std::collections::BTreeMap<u32, Vec<bool>>,
        path: Trajectory,
        variants: Vec<E>,
        opt: Option<Vec<i64>>,
        pair: (Vec<u8>, String),
    }

    fn nested(n: usize) -> Nested {
        Nested {
            rows: (0..n as u32).map(|i| (0..i).collect()).collect(),
            named: (0..n as u32).map(|i| (i, vec![true; i as usize])).collect(),
            path: Trajectory {
                states: (0..n).collect(),
                actions: (0..n).collect(),
                zeta_pi: vec![0.5; n],
            },
            variants: vec![
                E::Tuple(vec![1; n], 2),
                E::Struct { xs: vec![3; n] },
                E::New(vec![4; n]),
                E::Unit,
            ],
            opt: Some(vec![-1; n]),
            pair: (vec![5; n], "x".into()),
        }
    }

    #[test]
    fn cutting_while_writing_equals_cutting_afterwards() {
        for n in [0, 1, 3, 7] {
            for k in [0, 1, 2, 3, 5, 10] {
                let v = nested(n);
                let mut reference = json!({ "a": serde_json::to_value(&v).unwrap(), "n": n });
                cut_lists(&mut reference, k);
                let cuts = Cuts::new(Some(k));
                let mut got = json!({ "a": cuts.at("a", &v), "n": n });
                cuts.finish(&mut got);
                assert_eq!(got, reference, "n = {n}, k = {k}");
            }
        }
    }

    #[test]
    fn no_limit_is_the_full_value() {
        let v = nested(5);
        let cuts = Cuts::new(None);
        let mut got = cuts.at("", &v);
        cuts.finish(&mut got);
        assert_eq!(got, serde_json::to_value(&v).unwrap());
    }
}
