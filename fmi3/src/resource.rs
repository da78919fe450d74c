//! `resourcePath` of fmi3Instantiate*: FMI 3.0 passes the resources folder
//! as a native absolute file path with a trailing separator (§2.3.1), not a
//! URI as FMI 2.0 did, or NULL when there is none.

use std::path::{Path, PathBuf};

/// The resources folder named by `path`: absolute on this platform (the
/// trailing separator is optional here). Errors name what is wrong.
pub fn resource_dir(path: &str) -> Result<PathBuf, String> {
    if path.is_empty() {
        return Err("resourcePath is empty (NULL means no resources)".into());
    }
    if path.starts_with("file:") {
        return Err(format!(
            "resourcePath {path:?} is a URI; FMI 3.0 passes a file path (FMI 2.0's fmuResourceLocation was a URI)"
        ));
    }
    let p = Path::new(path);
    if !p.is_absolute() {
        return Err(format!("resourcePath {path:?} is not an absolute path"));
    }
    Ok(p.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths() {
        if cfg!(windows) {
            assert_eq!(resource_dir(r"C:\temp\MyFMU\resources\").unwrap(), PathBuf::from(r"C:\temp\MyFMU\resources\"));
            assert!(resource_dir(r"temp\resources").is_err());
        } else {
            assert_eq!(resource_dir("/tmp/x y/resources/").unwrap(), PathBuf::from("/tmp/x y/resources/"));
            assert_eq!(resource_dir("/tmp/été/resources").unwrap(), PathBuf::from("/tmp/été/resources"));
            assert!(resource_dir("tmp/resources/").unwrap_err().contains("not an absolute path"));
        }
        assert!(resource_dir("").unwrap_err().contains("empty"));
        assert!(resource_dir("file:///tmp/resources/").unwrap_err().contains("URI"));
    }
}
