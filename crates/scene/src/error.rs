//! Load errors.
use std::fmt;
use std::path::PathBuf;

/// A position in a text file (1-based line and column).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Location {
    /// 1-based line.
    pub line: u32,
    /// 1-based column.
    pub col: u32,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.col)
    }
}

/// Why a scene could not be loaded. Every message starts with the file's path.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// The file could not be opened or read.
    #[error("{}: cannot read the file: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// No loader reads files with this extension.
    #[error("{}: unsupported scene format '.{ext}' (supported: .dae, .ply, .obj, .gltf, .glb, .toml)", path.display())]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
        /// Its extension, lower case.
        ext: String,
    },
    /// The file is not an XML document at all.
    #[error("{}: not an XML document: {reason}", path.display())]
    NotXml {
        /// The file.
        path: PathBuf,
        /// What was found instead.
        reason: String,
    },
    /// The XML is malformed.
    #[error("{}:{loc}: XML syntax error: {message}", path.display())]
    Xml {
        /// The file.
        path: PathBuf,
        /// Where the parser stopped.
        loc: Location,
        /// The parser's message.
        message: String,
    },
    /// The file is malformed or invalid where no line applies (a binary glTF, a glTF
    /// validation error naming a JSON path, a referenced file that cannot be used).
    #[error("{}: {message}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong (for glTF validation errors, the JSON path of the offending value).
        message: String,
    },
    /// The document is well-formed XML but its content is invalid.
    #[error("{}:{loc}: <{element}>: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Where the offending element starts.
        loc: Location,
        /// The offending element's tag name.
        element: String,
        /// What is wrong.
        message: String,
    },
}
