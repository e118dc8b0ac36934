//! The server side: an object dictionary behind [`ObjectAccess`] and [`serve`], the
//! protocol around it.

use super::{SdoAbortCode, SdoData, SdoFrameError, SdoRequest, SdoResponse};
use crate::cob::NodeId;
use ergo_can_codec::CanFrame;

/// What a server's object dictionary does with expedited reads and writes. Implemented
/// by a device; [`serve`] does the protocol around it.
pub trait ObjectAccess {
    /// Reads object `index`/`sub` (1–4 bytes) or says why not.
    fn read(&mut self, index: u16, sub: u8) -> Result<SdoData, SdoAbortCode>;
    /// Writes object `index`/`sub` or says why not (length, range, access, state).
    fn write(&mut self, index: u16, sub: u8, data: SdoData) -> Result<(), SdoAbortCode>;
}

/// The server side: answers one request frame addressed to `server`. `None` if the frame
/// is not an SDO request to this server (other ID, extended, or not 8 bytes long: a
/// server cannot safely answer a frame it cannot parse) or is a client abort.
pub fn serve(server: NodeId, request: &CanFrame, od: &mut impl ObjectAccess) -> Option<CanFrame> {
    let response = match SdoRequest::decode(request, server) {
        Ok(SdoRequest::Upload { index, sub }) => match od.read(index, sub) {
            Ok(data) => SdoResponse::Uploaded { index, sub, data },
            Err(code) => SdoResponse::Abort { index, sub, code },
        },
        Ok(SdoRequest::Download { index, sub, data }) => match od.write(index, sub, data) {
            Ok(()) => SdoResponse::Downloaded { index, sub },
            Err(code) => SdoResponse::Abort { index, sub, code },
        },
        Ok(SdoRequest::Abort { .. }) => return None,
        Err(SdoFrameError::Unsupported { index, sub, .. }) => SdoResponse::Abort {
            index,
            sub,
            code: SdoAbortCode::COMMAND_SPECIFIER,
        },
        Err(SdoFrameError::Frame(_)) => return None,
    };
    Some(response.encode(server))
}
