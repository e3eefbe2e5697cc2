//! The wire contract as data: every payload's fields with their type, offset, size and unit,
//! and the code tables of its `u32` enumerations. `oats schema` writes Python, C and JSON from
//! it, so a node in another language is generated from the same declaration the mesh is built
//! from, never written by hand.
//!
//! Each payload declares its fields once more, beside its struct in `wire.rs`, with
//! [`wire_layout!`](crate::wire_layout). The macro takes offsets from `offset_of!` and refuses
//! to compile unless the listed fields tile the struct in order, so a field added to a struct
//! and forgotten here (or listed twice) is a build error, not a silently wrong schema.
//!
//! [`layout_hash`] condenses what a foreign reader depends on (type names, sizes, alignments,
//! field offsets and types, code values, service names) into one string; the run folder records
//! it, and a generated module can refuse a mesh whose hash differs from its own.

use serde::Serialize;
use sha2::{Digest, Sha256};

/// Bumped when the meaning of the contract changes without its layout changing (a field's unit,
/// the lockstep protocol); a layout change shows in [`layout_hash`] by itself.
pub const CONTRACT_VERSION: u32 = 1;

/// A field's scalar element type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Scalar {
    /// A 64-bit float (`double`).
    F64,
    /// An unsigned 64-bit integer.
    U64,
    /// An unsigned 32-bit integer (also every code).
    U32,
    /// A byte (a frame's pixels).
    U8,
}

impl Scalar {
    /// The Rust name: `f64`, `u64` or `u32`.
    pub fn name(self) -> &'static str {
        match self {
            Scalar::F64 => "f64",
            Scalar::U64 => "u64",
            Scalar::U32 => "u32",
            Scalar::U8 => "u8",
        }
    }
}

/// What one element of a field is: a scalar or another wire struct.
#[derive(Debug, Clone, Copy)]
pub enum Element {
    /// A scalar of this type.
    Scalar(Scalar),
    /// A nested wire struct, by its layout.
    Struct(fn() -> StructLayout),
}

impl Element {
    /// `f64`, `u32`, … or the struct's iceoryx2 type name.
    pub fn name(self) -> String {
        match self {
            Element::Scalar(s) => s.name().to_string(),
            Element::Struct(layout) => layout().type_name.to_string(),
        }
    }
}

/// One field of a wire struct.
#[derive(Debug, Clone)]
pub struct Field {
    /// The field's Rust name.
    pub name: &'static str,
    /// Bytes from the start of the struct.
    pub offset: usize,
    /// Bytes of the whole field (every element of an array).
    pub size: usize,
    /// What one element of the field is.
    pub element: Element,
    /// Array dimensions, outermost first; empty for a single element.
    pub dims: Vec<usize>,
    /// The SI unit of the values (`m`, `m/s`, `rad`, `s`, `ns`), empty where there is none.
    pub unit: &'static str,
    /// For a `u32` code: the code table it holds (see [`CodeTable`]).
    pub codes: Option<fn() -> CodeTable>,
}

/// The layout of one `#[repr(C)]` wire struct.
#[derive(Debug, Clone)]
pub struct StructLayout {
    /// The Rust name (`VehicleState`), used for generated class and struct names.
    pub name: &'static str,
    /// The iceoryx2 type name (`oats::VehicleState`): publishers and subscribers of every
    /// language must give exactly this one.
    pub type_name: &'static str,
    /// Bytes of the struct, `size_of`.
    pub size: usize,
    /// Alignment of the struct, bytes.
    pub align: usize,
    /// The fields in declaration order, which is offset order.
    pub fields: Vec<Field>,
}

/// The values of a wire enumeration (a `u32` code on the wire).
#[derive(Debug, Clone, Serialize)]
pub struct CodeTable {
    /// The enumeration's Rust name (`EstimateMode`).
    pub name: &'static str,
    /// `(code, Rust variant name, the name users see)`.
    pub values: Vec<(u32, &'static str, &'static str)>,
}

/// A type that can be a field of a wire struct.
pub trait WireField {
    /// What one element of a field of this type is.
    fn element() -> Element;
    /// Array dimensions, outermost first.
    fn dims() -> Vec<usize> {
        Vec::new()
    }
}

/// A wire struct with a declared layout (see [`wire_layout!`](crate::wire_layout)).
pub trait WireLayout {
    /// The declared layout: name, size, alignment and every field.
    fn layout() -> StructLayout;
}

impl WireField for f64 {
    fn element() -> Element {
        Element::Scalar(Scalar::F64)
    }
}
impl WireField for u64 {
    fn element() -> Element {
        Element::Scalar(Scalar::U64)
    }
}
impl WireField for u32 {
    fn element() -> Element {
        Element::Scalar(Scalar::U32)
    }
}
impl WireField for u8 {
    fn element() -> Element {
        Element::Scalar(Scalar::U8)
    }
}
impl<T: WireField, const N: usize> WireField for [T; N] {
    fn element() -> Element {
        T::element()
    }
    fn dims() -> Vec<usize> {
        let mut dims = vec![N];
        dims.extend(T::dims());
        dims
    }
}

/// Bytes of the field a projection reaches (the macro's compile-time completeness check).
pub const fn size_of_field<S, T>(_field: fn(&S) -> &T) -> usize {
    std::mem::size_of::<T>()
}

/// The element and dimensions of the field a projection reaches.
pub fn type_of_field<S, T: WireField>(_field: fn(&S) -> &T) -> (Element, Vec<usize>) {
    (T::element(), T::dims())
}

/// Declares the layout of a wire struct: every field in order, with its unit (`name: "m"`)
/// and, for a code, its table (`name => Table`). Fails to compile unless the fields listed
/// tile the struct exactly, in order.
#[macro_export]
macro_rules! wire_layout {
    ($ty:ident { $($field:ident $(: $unit:literal)? $(=> $codes:ident)?),+ $(,)? }) => {
        impl $crate::layout::WireLayout for $ty {
            fn layout() -> $crate::layout::StructLayout {
                $crate::layout::StructLayout {
                    name: stringify!($ty),
                    // SAFETY: a getter of the name the type was declared with; the unsafety
                    // is the implementer's promise about the layout, which this describes.
                    type_name: unsafe { <$ty as iceoryx2::prelude::ZeroCopySend>::type_name() },
                    size: std::mem::size_of::<$ty>(),
                    align: std::mem::align_of::<$ty>(),
                    fields: vec![$({
                        let (element, dims) =
                            $crate::layout::type_of_field(|s: &$ty| &s.$field);
                        $crate::layout::Field {
                            name: stringify!($field),
                            offset: std::mem::offset_of!($ty, $field),
                            size: $crate::layout::size_of_field(|s: &$ty| &s.$field),
                            element,
                            dims,
                            unit: $crate::wire_layout!(@unit $($unit)?),
                            codes: $crate::wire_layout!(@codes $($codes)?),
                        }
                    }),+],
                }
            }
        }

        impl $crate::layout::WireField for $ty {
            fn element() -> $crate::layout::Element {
                $crate::layout::Element::Struct(<$ty as $crate::layout::WireLayout>::layout)
            }
        }

        // The fields listed tile the struct: in order, each where the one before ends, the
        // last ending at its size (a field missing, listed twice or out of order fails here).
        const _: () = {
            let fields = [$((
                std::mem::offset_of!($ty, $field),
                $crate::layout::size_of_field(|s: &$ty| &s.$field),
            )),+];
            let mut end = 0;
            let mut i = 0;
            while i < fields.len() {
                assert!(
                    fields[i].0 == end,
                    concat!("wire_layout!(", stringify!($ty), "): the fields listed do not tile the struct")
                );
                end += fields[i].1;
                i += 1;
            }
            assert!(
                end == std::mem::size_of::<$ty>(),
                concat!("wire_layout!(", stringify!($ty), ") does not list every field")
            );
        };
    };
    (@unit) => { "" };
    (@unit $unit:literal) => { $unit };
    (@codes) => { None };
    (@codes $codes:ident) => { Some($codes::code_table) };
}

/// Every struct a list of layouts reaches (themselves and their fields' structs), each once,
/// those a struct depends on first: the order C and Python need their definitions in.
pub fn structs_reached(roots: &[StructLayout]) -> Vec<StructLayout> {
    fn visit(s: StructLayout, out: &mut Vec<StructLayout>) {
        if out.iter().any(|o| o.type_name == s.type_name) {
            return;
        }
        for f in &s.fields {
            if let Element::Struct(inner) = f.element {
                visit(inner(), out);
            }
        }
        out.push(s);
    }
    let mut out = Vec::new();
    for r in roots {
        visit(r.clone(), &mut out);
    }
    out
}

/// Every code table the fields of these structs hold, each once, in the order first met.
pub fn code_tables(structs: &[StructLayout]) -> Vec<CodeTable> {
    let mut out: Vec<CodeTable> = Vec::new();
    for f in structs.iter().flat_map(|s| &s.fields) {
        if let Some(table) = f.codes.map(|t| t()) {
            if !out.iter().any(|o| o.name == table.name) {
                out.push(table);
            }
        }
    }
    out
}

/// A topic as a foreign node sees it.
#[derive(Debug, Clone)]
pub struct TopicLayout {
    /// Short name (`vehicle_state`).
    pub name: &'static str,
    /// The iceoryx2 service name below the mesh's prefix (`oats/vehicle_state`).
    pub service: &'static str,
    /// The service that publishes it.
    pub publisher: &'static str,
    /// Place in the lockstep chain, upstream first.
    pub chain_position: Option<usize>,
    /// Whether a publisher notifies the topic's event service after each sample.
    pub wakes_readers: bool,
    /// Readers (subscribers) the topic's service allows.
    pub max_readers: usize,
    /// The most samples one reader's buffer may hold.
    pub reader_buffer: usize,
    /// The layout of the sample the topic carries.
    pub payload: StructLayout,
}

/// The hash of everything a foreign reader's code depends on: 16 hex digits of a SHA-256 over
/// the topics' services and the structs' and code tables' layouts, in a fixed text form.
pub fn layout_hash(topics: &[TopicLayout]) -> String {
    let payloads: Vec<StructLayout> = topics.iter().map(|t| t.payload.clone()).collect();
    let structs = structs_reached(&payloads);
    let mut text = format!("contract {CONTRACT_VERSION}\n");
    for t in topics {
        text += &format!(
            "topic {} {} chain {:?} wakes {} readers {} buffer {}\n",
            t.service,
            t.payload.type_name,
            t.chain_position,
            t.wakes_readers,
            t.max_readers,
            t.reader_buffer
        );
    }
    for s in &structs {
        text += &format!("struct {} {} {}\n", s.type_name, s.size, s.align);
        for f in &s.fields {
            text += &format!(
                "  {} {} {} {} {:?}\n",
                f.name,
                f.offset,
                f.size,
                f.element.name(),
                f.dims
            );
        }
    }
    for c in code_tables(&structs) {
        text += &format!("codes {}\n", c.name);
        for (code, variant, _) in &c.values {
            text += &format!("  {variant} {code}\n");
        }
    }
    let digest = Sha256::digest(text.as_bytes());
    digest[..8].iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::ZeroCopySend;

    #[repr(C)]
    #[derive(Debug, Clone, Copy, ZeroCopySend)]
    #[type_name("test::Inner")]
    struct Inner {
        a: f64,
        b: [u32; 2],
    }
    wire_layout!(Inner { a: "m", b });

    #[repr(C)]
    #[derive(Debug, Clone, Copy, ZeroCopySend)]
    #[type_name("test::Outer")]
    struct Outer {
        tick: u64,
        inner: [[Inner; 2]; 3],
    }
    wire_layout!(Outer { tick, inner });

    #[test]
    fn a_layout_has_offsets_sizes_and_nested_dimensions() {
        let o = Outer::layout();
        assert_eq!(o.type_name, "test::Outer");
        assert_eq!((o.size, o.align), (8 + 6 * 16, 8));
        let inner = &o.fields[1];
        assert_eq!((inner.offset, inner.size), (8, 96));
        assert_eq!(inner.dims, vec![3, 2]);
        assert_eq!(inner.element.name(), "test::Inner");
        let i = Inner::layout();
        assert_eq!(i.fields[0].unit, "m");
        assert_eq!((i.fields[1].offset, i.fields[1].dims.clone()), (8, vec![2]));
    }

    #[test]
    fn nested_structs_come_before_the_structs_that_hold_them() {
        let all = structs_reached(&[Outer::layout(), Inner::layout()]);
        let names: Vec<_> = all.iter().map(|s| s.type_name).collect();
        assert_eq!(names, vec!["test::Inner", "test::Outer"]);
    }

    fn topic(payload: StructLayout) -> TopicLayout {
        TopicLayout {
            name: "t",
            service: "oats/t",
            publisher: "p",
            chain_position: None,
            wakes_readers: true,
            max_readers: 8,
            reader_buffer: 1024,
            payload,
        }
    }

    #[test]
    fn the_hash_changes_with_the_layout_and_not_with_units() {
        let base = layout_hash(&[topic(Outer::layout())]);
        assert_eq!(base.len(), 16);
        assert_eq!(base, layout_hash(&[topic(Outer::layout())]));
        let mut moved = Outer::layout();
        moved.fields[1].offset += 8;
        assert_ne!(base, layout_hash(&[topic(moved)]));
        let mut renamed = topic(Outer::layout());
        renamed.service = "oats/other";
        assert_ne!(base, layout_hash(&[renamed]));
        let mut added = Outer::layout();
        added.size += 8;
        added.fields.push(Field {
            name: "extra",
            offset: 104,
            size: 8,
            element: Element::Scalar(Scalar::F64),
            dims: Vec::new(),
            unit: "",
            codes: None,
        });
        assert_ne!(base, layout_hash(&[topic(added)]));
        let mut unit = Outer::layout();
        unit.fields[0].unit = "s";
        assert_eq!(base, layout_hash(&[topic(unit)]));
    }
}
