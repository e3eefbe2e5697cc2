//! The documentation of the wire structs and their fields, as their doc comments say it: read
//! from the JSON Schemas `schemars` derives from the same comments, so the generated Python,
//! C and JSON carry the Rust documentation without a second copy.

use oats_shared::topic::{visit_all, Topic, TopicVisitor};
use serde_json::Value;
use std::collections::BTreeMap;

/// Doc text by struct name, and by struct and field name.
#[derive(Debug, Default)]
pub struct Docs {
    structs: BTreeMap<String, String>,
    fields: BTreeMap<(String, String), String>,
}

impl Docs {
    /// The docs of every topic's payload and of the structs they hold.
    pub fn of_every_topic() -> Docs {
        struct Collect(Docs);
        impl TopicVisitor for Collect {
            fn visit<T: Topic>(&mut self) {
                let schema = serde_json::to_value(schemars::schema_for!(T::Payload))
                    .expect("a schema is JSON");
                self.0.add(&schema);
            }
        }
        let mut c = Collect(Docs::default());
        visit_all(&mut c);
        // The large topics, which have no row in the table.
        let frame = serde_json::to_value(schemars::schema_for!(
            <oats_shared::topic::CameraFrameTopic as oats_shared::topic::LargeTopic>::Payload
        ))
        .expect("a schema is JSON");
        c.0.add(&frame);
        c.0
    }

    /// Adds a root schema (titled with its struct's name) and its `$defs`.
    fn add(&mut self, schema: &Value) {
        if let Some(title) = schema.get("title").and_then(Value::as_str) {
            self.add_struct(title, schema);
        }
        if let Some(defs) = schema.get("$defs").and_then(Value::as_object) {
            for (name, def) in defs {
                self.add_struct(name, def);
            }
        }
    }

    fn add_struct(&mut self, name: &str, schema: &Value) {
        if let Some(d) = schema.get("description").and_then(Value::as_str) {
            self.structs.insert(name.to_string(), one_line(d));
        }
        let Some(props) = schema.get("properties").and_then(Value::as_object) else {
            return;
        };
        for (field, p) in props {
            if let Some(d) = p.get("description").and_then(Value::as_str) {
                self.fields
                    .insert((name.to_string(), field.clone()), one_line(d));
            }
        }
    }

    pub fn of_struct(&self, name: &str) -> String {
        self.structs.get(name).cloned().unwrap_or_default()
    }

    pub fn of_field(&self, s: &str, field: &str) -> String {
        self.fields
            .get(&(s.to_string(), field.to_string()))
            .cloned()
            .unwrap_or_default()
    }
}

/// Doc comments wrap and link (``[`Type`]``); a generated comment is one line of plain text.
fn one_line(text: &str) -> String {
    text.split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .replace("[`", "`")
        .replace("`]", "`")
}
