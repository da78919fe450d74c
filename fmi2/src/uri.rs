//! `fmuResourceLocation` → file-system path.
//!
//! FMI 2.0 passes the resources directory as a URI (RFC 3986, RFC 8089).
//! Importers send `file:///abs/path`, `file:/abs/path`,
//! `file://localhost/abs/path`, on Windows `file:///C:/path` (also `C|`, and
//! `file:C:/path`, RFC 8089 appendix E.2),
//! often with percent-escapes (`%20`). The URI is parsed by the `url` crate
//! (WHATWG URL parsing: host, drive letters, dot segments); the path is
//! then made for the platform: on Windows a leading drive letter gives
//! `C:/path` and a host other than localhost a UNC path `//host/share`; on
//! other platforms the path is the URI's path and a remote host is refused.
//! Anything else is reported to the caller.

use std::path::PathBuf;

/// Path conventions of the platform the path is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// POSIX: `/tmp/x`.
    Posix,
    /// Windows: `C:/x`, `//server/share/x`.
    Windows,
}

impl Style {
    /// The platform this FMU binary runs on.
    pub const HOST: Style = if cfg!(windows) { Style::Windows } else { Style::Posix };
}

/// Parse a `file:` URI into a path for this platform. Errors name what is wrong.
pub fn resource_path(uri: &str) -> Result<PathBuf, String> {
    resource_path_for(uri, Style::HOST).map(PathBuf::from)
}

/// `%` must start an escape of two hex digits (the URL parser passes a bad
/// one through unchanged; here it is an error).
fn check_escapes(s: &str) -> bool {
    let b = s.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = |k: usize| b.get(k).is_some_and(u8::is_ascii_hexdigit);
            if !(hex(i + 1) && hex(i + 2)) {
                return false;
            }
            i += 3;
        } else {
            i += 1;
        }
    }
    true
}

fn is_drive(segment: &str) -> bool {
    let b = segment.as_bytes();
    b.len() == 2 && b[0].is_ascii_alphabetic() && (b[1] == b':' || b[1] == b'|')
}

/// [`resource_path`] for a given platform style (so both are tested on any
/// host). The result uses `/` as separator, which Windows accepts.
pub fn resource_path_for(uri: &str, style: Style) -> Result<String, String> {
    let scheme_end = uri.find(':').ok_or_else(|| format!("resource location {uri:?} is not a file: URI"))?;
    if !uri[..scheme_end].eq_ignore_ascii_case("file") {
        return Err(format!("resource location {uri:?} is not a file: URI"));
    }
    // "file:relative/path" would be read as "/relative/path" by the WHATWG
    // rules; an FMU's resources are always an absolute location. On Windows
    // "file:C:/path" (RFC 8089, appendix E.2) is one: read as file:///C:/path.
    let rest = &uri[scheme_end + 1..];
    let dos = style == Style::Windows
        && rest.len() >= 2
        && is_drive(&rest[..2])
        && rest[2..].chars().next().is_none_or(|c| c == '/' || c == '\\');
    if !rest.starts_with('/') && !dos {
        return Err(format!("resource location {uri:?} is not an absolute path"));
    }
    let owned;
    let uri_to_parse = if dos {
        owned = format!("file:///{rest}");
        owned.as_str()
    } else {
        uri
    };
    let url = url::Url::parse(uri_to_parse).map_err(|e| format!("resource location {uri:?} is not a valid URI: {e}"))?;
    let host = url.host_str().unwrap_or("");
    let remote = !(host.is_empty() || host.eq_ignore_ascii_case("localhost"));
    if remote && style == Style::Posix {
        return Err(format!("resource location {uri:?} names a remote host {host:?}"));
    }
    let path = url.path();
    if !check_escapes(path) {
        return Err(format!("resource location {uri:?} has a bad percent-escape"));
    }
    let mut out = String::new();
    let segments: Vec<&str> = url.path_segments().map(|s| s.collect()).unwrap_or_default();
    for (i, seg) in segments.iter().enumerate() {
        let seg = percent_encoding::percent_decode_str(seg)
            .decode_utf8()
            .map_err(|_| format!("resource location {uri:?} is not UTF-8 after decoding"))?;
        if i == 0 && style == Style::Windows && !remote && is_drive(&seg) {
            // file:///C:/x -> C:/x
            out.push(seg.as_bytes()[0] as char);
            out.push(':');
            continue;
        }
        out.push('/');
        out.push_str(&seg);
    }
    if out.is_empty() {
        out.push('/');
    }
    if remote {
        // Windows: file://server/share/x -> //server/share/x (UNC).
        out = format!("//{host}{out}");
    } else if style == Style::Windows && out.len() == 2 && out.ends_with(':') {
        out.push('/');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use Style::*;

    fn posix(uri: &str) -> Result<String, String> {
        resource_path_for(uri, Posix)
    }

    fn windows(uri: &str) -> Result<String, String> {
        resource_path_for(uri, Windows)
    }

    #[test]
    fn forms_of_file_uri() {
        let want = "/tmp/x y/resources";
        assert_eq!(posix("file:///tmp/x%20y/resources").unwrap(), want);
        assert_eq!(posix("file:/tmp/x%20y/resources").unwrap(), want);
        assert_eq!(posix("file://localhost/tmp/x%20y/resources").unwrap(), want);
        assert_eq!(posix("FILE://LOCALHOST/tmp/x%20y/resources").unwrap(), want);
        assert_eq!(posix("file:///tmp/a%2Fb%25").unwrap(), "/tmp/a/b%");
        assert_eq!(posix("file:///tmp/r/").unwrap(), "/tmp/r/");
        assert_eq!(posix("file:///").unwrap(), "/");
        // Query and fragment are not part of the path.
        assert_eq!(posix("file:///tmp/r?x=1#y").unwrap(), "/tmp/r");
        // Non-ASCII, encoded or not.
        assert_eq!(posix("file:///tmp/%C3%A9t%C3%A9").unwrap(), "/tmp/été");
        assert_eq!(posix("file:///tmp/été").unwrap(), "/tmp/été");
        assert_eq!(resource_path("file:///tmp/x%20y").unwrap(), PathBuf::from("/tmp/x y"));
    }

    #[test]
    fn windows_drive_letters() {
        assert_eq!(windows("file:///C:/x").unwrap(), "C:/x");
        assert_eq!(windows("file:///C:/Program%20Files/FMU/resources").unwrap(), "C:/Program Files/FMU/resources");
        assert_eq!(windows("file:///Z:/tmp/TrackedVehicle/resources/").unwrap(), "Z:/tmp/TrackedVehicle/resources/");
        assert_eq!(windows("file:///c|/x").unwrap(), "c:/x");
        assert_eq!(windows("file://localhost/D:/data").unwrap(), "D:/data");
        assert_eq!(windows("file:/C:/x").unwrap(), "C:/x");
        // RFC 8089, appendix E.2: a drive letter right after "file:".
        assert_eq!(windows("file:C:/tv%20wine/resources").unwrap(), "C:/tv wine/resources");
        assert_eq!(windows("file:c|/x").unwrap(), "c:/x");
        assert_eq!(windows("file:///C:").unwrap(), "C:/");
        assert_eq!(windows("file:///C:/").unwrap(), "C:/");
        // A UNC share.
        assert_eq!(windows("file://server/share/r").unwrap(), "//server/share/r");
        // No drive: rooted on the current drive.
        assert_eq!(windows("file:///tmp/r").unwrap(), "/tmp/r");
        // On POSIX a drive letter is just a directory name.
        assert_eq!(posix("file:///C:/x").unwrap(), "/C:/x");
        if cfg!(windows) {
            assert_eq!(resource_path("file:///C:/x").unwrap(), PathBuf::from("C:/x"));
        }
    }

    #[test]
    fn bad_uris() {
        assert!(posix("http://example.org/r").unwrap_err().contains("not a file: URI"));
        assert!(posix("no scheme at all").unwrap_err().contains("not a file: URI"));
        assert!(posix("").unwrap_err().contains("not a file: URI"));
        assert!(posix("file://server/share").unwrap_err().contains("remote host"));
        assert!(posix("file:relative/path").unwrap_err().contains("absolute"));
        assert!(posix("file:C:/x").unwrap_err().contains("absolute"));
        assert!(windows("file:Cx/x").unwrap_err().contains("absolute"));
        assert!(posix("file:///tmp/%zz").unwrap_err().contains("percent"));
        assert!(posix("file:///tmp/%2").unwrap_err().contains("percent"));
        assert!(posix("file:///tmp/%").unwrap_err().contains("percent"));
        assert!(posix("file:///tmp/%ff").unwrap_err().contains("UTF-8"));
        assert!(posix("file://[::1/x").unwrap_err().contains("not a valid URI"));
    }
}
