//! A run's opening at a solver host: before its first batch, a run's bridge
//! ships its layout (its file's text, or a built-in name) in a query to the
//! host (`keys::open`). A host serves runs of any layout, each with a solver
//! of that layout; it answers [`Answer::Accepted`] at once and
//! [`Answer::Ready`] once that solver is up, or refuses in one line.

use std::path::Path;

use world::Layout;

/// A run's layout, as it crosses to a solver host.
#[derive(Clone, Debug, PartialEq)]
pub enum ShippedLayout {
    /// A built-in layout (`tiny`, `small`, ...), which every build has.
    Builtin(String),
    /// A layout file's text, and the file's name on the run's host.
    File {
        /// Where the run read it: how the host's messages name it.
        origin: String,
        /// Its TOML.
        text: String,
    },
}

/// A layout that cannot be shipped or read back: one line naming it.
#[derive(Debug, thiserror::Error)]
pub enum LayoutError {
    /// The run's `--layout` file cannot be read.
    #[error("{origin}: cannot read the layout: {problem}")]
    Unreadable {
        /// The file.
        origin: String,
        /// Why.
        problem: String,
    },
    /// Not a layout (the file's own error, or a built-in name this build lacks).
    #[error("{0}")]
    Invalid(String),
    /// Bytes that are not a shipped layout at all.
    #[error("not a shipped layout: {0}")]
    Malformed(String),
}

impl ShippedLayout {
    /// What `--layout PATH` names (the built-in small world without one), read
    /// and checked: the layout shipped, and the layout itself.
    pub fn from_arg(path: Option<&Path>) -> Result<(ShippedLayout, Layout), LayoutError> {
        let Some(path) = path else {
            return Ok((ShippedLayout::Builtin("small".into()), Layout::default_small()));
        };
        let builtin = path
            .to_str()
            .filter(|_| !path.exists())
            .and_then(|name| Layout::builtin(name).map(|layout| (ShippedLayout::Builtin(name.into()), layout)));
        if let Some(shipped) = builtin {
            return Ok(shipped);
        }
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| LayoutError::Unreadable {
            origin: origin.clone(),
            problem: e.to_string(),
        })?;
        let shipped = ShippedLayout::File { origin, text };
        let layout = shipped.layout()?;
        Ok((shipped, layout))
    }

    /// The layout it names.
    pub fn layout(&self) -> Result<Layout, LayoutError> {
        match self {
            ShippedLayout::Builtin(name) => Layout::builtin(name)
                .ok_or_else(|| LayoutError::Invalid(format!("`{name}` is not a built-in layout of this build"))),
            ShippedLayout::File { origin, text } => {
                Layout::from_toml(text, origin).map_err(|e| LayoutError::Invalid(e.to_string()))
            }
        }
    }

    /// How messages name it: its file, or the built-in name.
    pub fn origin(&self) -> &str {
        match self {
            ShippedLayout::Builtin(name) => name,
            ShippedLayout::File { origin, .. } => origin,
        }
    }

    /// Its bytes on the wire (JSON: `{"builtin": NAME}` or `{"origin": FILE, "text": TOML}`).
    pub fn encode(&self) -> Vec<u8> {
        let value = match self {
            ShippedLayout::Builtin(name) => serde_json::json!({ "builtin": name }),
            ShippedLayout::File { origin, text } => serde_json::json!({ "origin": origin, "text": text }),
        };
        value.to_string().into_bytes()
    }

    /// A shipped layout from its bytes (not yet read: see [`ShippedLayout::layout`]).
    pub fn decode(bytes: &[u8]) -> Result<ShippedLayout, LayoutError> {
        let value: serde_json::Value =
            serde_json::from_slice(bytes).map_err(|e| LayoutError::Malformed(e.to_string()))?;
        let field = |name: &str| value.get(name).and_then(serde_json::Value::as_str).map(String::from);
        match (field("builtin"), field("origin"), field("text")) {
            (Some(name), None, None) => Ok(ShippedLayout::Builtin(name)),
            (None, Some(origin), Some(text)) => Ok(ShippedLayout::File { origin, text }),
            _ => Err(LayoutError::Malformed(
                "neither a built-in name nor a file's origin and text".into(),
            )),
        }
    }
}

/// A host's answer to an opening (a refusal is a Zenoh error reply, its reason the text).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Answer {
    /// The host takes the run: its solver for the layout is up, or starting.
    Accepted,
    /// Its solver for the layout serves: batches may come.
    Ready,
}

impl Answer {
    /// Its bytes on the wire.
    pub fn encode(self) -> &'static [u8] {
        match self {
            Answer::Accepted => b"accepted",
            Answer::Ready => b"ready",
        }
    }

    /// The answer of `bytes`, if they are one.
    pub fn decode(bytes: &[u8]) -> Option<Answer> {
        [Answer::Accepted, Answer::Ready]
            .into_iter()
            .find(|a| a.encode() == bytes)
    }
}

/// A layout's size and fingerprint, as refusals name it: `5x5, fingerprint 1f…`.
pub fn describe(layout: &Layout) -> String {
    format!(
        "{}x{}, fingerprint {:016x}",
        layout.width(),
        layout.height(),
        layout.fingerprint()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_layouts_read_back_as_they_were_sent() {
        let tiny = ShippedLayout::Builtin("tiny".into());
        assert_eq!(ShippedLayout::decode(&tiny.encode()).unwrap(), tiny);
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/layouts/small.toml")).unwrap();
        let file = ShippedLayout::File {
            origin: "my/small.toml".into(),
            text,
        };
        let back = ShippedLayout::decode(&file.encode()).unwrap();
        assert_eq!(back, file);
        assert_eq!(
            back.layout().unwrap().fingerprint(),
            Layout::default_small().fingerprint()
        );
        assert_eq!(back.origin(), "my/small.toml");
    }

    #[test]
    fn what_is_not_a_layout_is_refused_in_one_line() {
        let huge = ShippedLayout::Builtin("huge".into()).layout().unwrap_err();
        assert_eq!(huge.to_string(), "`huge` is not a built-in layout of this build");
        let bad = ShippedLayout::File {
            origin: "bad.toml".into(),
            text: "width = 1".into(),
        };
        assert!(bad.layout().unwrap_err().to_string().starts_with("bad.toml"));
        assert!(ShippedLayout::decode(b"{}").is_err() && ShippedLayout::decode(b"\xff").is_err());
        let missing = ShippedLayout::from_arg(Some(Path::new("/nonexistent/l.toml"))).unwrap_err();
        assert!(
            missing
                .to_string()
                .starts_with("/nonexistent/l.toml: cannot read the layout")
        );
        let (name, _) = ShippedLayout::from_arg(Some(Path::new("tiny"))).unwrap();
        assert_eq!(name, ShippedLayout::Builtin("tiny".into()));
    }

    #[test]
    fn answers_read_back() {
        for a in [Answer::Accepted, Answer::Ready] {
            assert_eq!(Answer::decode(a.encode()), Some(a));
        }
        assert_eq!(Answer::decode(b"maybe"), None);
    }
}
