//! Errors of scene loading, each naming the file and where in it.

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}:{line}: {msg}", path.display())]
    Parse { path: PathBuf, line: usize, msg: String },
    #[error("{}: {msg}", path.display())]
    Invalid { path: PathBuf, msg: String },
}

impl SceneError {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        SceneError::Io { path: path.to_path_buf(), source }
    }
    pub fn parse(path: &Path, line: usize, msg: impl Into<String>) -> Self {
        SceneError::Parse { path: path.to_path_buf(), line, msg: msg.into() }
    }
    pub fn invalid(path: &Path, msg: impl Into<String>) -> Self {
        SceneError::Invalid { path: path.to_path_buf(), msg: msg.into() }
    }
}
