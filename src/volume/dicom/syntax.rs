//! Transfer syntaxes: their names for the errors, and which ocray decodes.

use crate::volume::io::LoadError;
use std::path::Path;

/// RLE Lossless.
pub(super) const RLE: &str = "1.2.840.10008.1.2.5";
/// Uncompressed syntaxes whose pixel data ocray reads as stored.
pub(super) const NATIVE: [&str; 3] = ["1.2.840.10008.1.2", "1.2.840.10008.1.2.1", "1.2.840.10008.1.2.1.99"];

/// A transfer syntax's usual name, for the errors.
pub(super) fn syntax_name(uid: &str) -> &'static str {
    match uid {
        "1.2.840.10008.1.2" => "Implicit VR Little Endian",
        "1.2.840.10008.1.2.1" => "Explicit VR Little Endian",
        "1.2.840.10008.1.2.1.99" => "Deflated Explicit VR Little Endian",
        "1.2.840.10008.1.2.2" => "Explicit VR Big Endian",
        "1.2.840.10008.1.2.4.50" => "JPEG Baseline",
        "1.2.840.10008.1.2.4.51" => "JPEG Extended",
        "1.2.840.10008.1.2.4.57" | "1.2.840.10008.1.2.4.70" => "JPEG Lossless",
        "1.2.840.10008.1.2.4.80" | "1.2.840.10008.1.2.4.81" => "JPEG-LS",
        "1.2.840.10008.1.2.4.90" | "1.2.840.10008.1.2.4.91" => "JPEG 2000",
        "1.2.840.10008.1.2.4.201" | "1.2.840.10008.1.2.4.202" | "1.2.840.10008.1.2.4.203" => "HTJ2K",
        "1.2.840.10008.1.2.4.100"
        | "1.2.840.10008.1.2.4.101"
        | "1.2.840.10008.1.2.4.102"
        | "1.2.840.10008.1.2.4.103"
        | "1.2.840.10008.1.2.4.104"
        | "1.2.840.10008.1.2.4.105"
        | "1.2.840.10008.1.2.4.106"
        | "1.2.840.10008.1.2.4.107"
        | "1.2.840.10008.1.2.4.108" => "MPEG video",
        "1.2.840.10008.1.2.4.110" | "1.2.840.10008.1.2.4.111" | "1.2.840.10008.1.2.4.112" => "JPEG XL",
        "1.2.840.10008.1.2.5" => "RLE Lossless",
        _ => "compressed or unknown",
    }
}

/// Refuses a transfer syntax ocray cannot decode, by name.
pub(super) fn check_syntax(path: &Path, uid: &str) -> Result<(), LoadError> {
    use dicom_encoding::transfer_syntax::TransferSyntaxIndex;
    let refuse = |why: &str| {
        Err(LoadError::new(path, format!("unsupported DICOM transfer syntax {uid} ({}): {why}", syntax_name(uid))))
    };
    match uid {
        // Retired, and read by no current writer.
        "1.2.840.10008.1.2.2" => refuse("big-endian files are not supported (convert to little endian)"),
        // dicom-rs' `charls` feature builds CharLS from its bundled C++
        // source with cmake (not Debian's libcharls-dev): not built in.
        "1.2.840.10008.1.2.4.80" | "1.2.840.10008.1.2.4.81" => refuse("no JPEG-LS decoder is built in"),
        _ if NATIVE.contains(&uid) => Ok(()),
        _ => match dicom_transfer_syntax_registry::TransferSyntaxRegistry.get(uid) {
            Some(ts) if ts.can_decode_all() => Ok(()),
            _ => refuse("no decoder for it is built in"),
        },
    }
}
