//! The plain frame type shared by codec, transports and simulator.

/// Largest payload of a classic CAN frame.
pub const CLASSIC_MAX_LEN: usize = 8;
/// Largest payload of a CAN FD frame.
pub const FD_MAX_LEN: usize = 64;
/// Largest 11-bit identifier.
pub const STANDARD_ID_MAX: u32 = 0x7FF;
/// Largest 29-bit identifier.
pub const EXTENDED_ID_MAX: u32 = 0x1FFF_FFFF;

/// Why a [`CanFrame`] cannot exist on a bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FrameError {
    /// Identifier above 0x7FF (standard) or 0x1FFF_FFFF (extended).
    IdOutOfRange,
    /// Payload longer than 8 bytes (classic) or 64 bytes (FD).
    TooLong,
    /// FD payload length not one of 0..=8, 12, 16, 20, 24, 32, 48, 64.
    InvalidFdLength,
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            FrameError::IdOutOfRange => "CAN identifier out of range",
            FrameError::TooLong => "CAN payload too long",
            FrameError::InvalidFdLength => "CAN FD payload length is not a valid DLC length",
        })
    }
}

/// One CAN or CAN FD data frame. Plain data, `Copy`, 72 bytes of payload storage so the
/// same type carries both formats without allocation.
///
/// Bytes of `data` at index `>= len` are ignored by every consumer (and zero when built
/// with the constructors here).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    /// Identifier (11-bit unless `extended`).
    pub id: u32,
    /// 29-bit identifier format.
    pub extended: bool,
    /// CAN FD frame (FDF set). Classic frames carry at most 8 bytes.
    pub fd: bool,
    /// Bit-rate switch for the data phase (FD only; ignored for classic frames).
    pub brs: bool,
    /// Payload length in bytes.
    pub len: u8,
    /// Payload; only `data[..len]` is meaningful.
    pub data: [u8; FD_MAX_LEN],
}

impl Default for CanFrame {
    fn default() -> Self {
        CanFrame {
            id: 0,
            extended: false,
            fd: false,
            brs: false,
            len: 0,
            data: [0; FD_MAX_LEN],
        }
    }
}

impl core::fmt::Debug for CanFrame {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "CanFrame({:03X}", self.id)?;
        if self.extended {
            f.write_str(" ext")?;
        }
        if self.fd {
            f.write_str(if self.brs { " fd+brs" } else { " fd" })?;
        }
        f.write_str(" [")?;
        for (i, b) in self.payload().iter().enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            write!(f, "{b:02X}")?;
        }
        f.write_str("])")
    }
}

/// Valid CAN FD payload lengths above 8.
const FD_LENGTHS: [u8; 7] = [12, 16, 20, 24, 32, 48, 64];

/// Whether `len` is a payload length a CAN FD DLC can express.
pub const fn is_valid_fd_len(len: usize) -> bool {
    if len <= 8 {
        return true;
    }
    let mut i = 0;
    while i < FD_LENGTHS.len() {
        if FD_LENGTHS[i] as usize == len {
            return true;
        }
        i += 1;
    }
    false
}

impl CanFrame {
    /// A classic frame with a standard (11-bit) ID.
    pub fn new(id: u32, payload: &[u8]) -> Result<Self, FrameError> {
        Self::build(id, false, false, payload)
    }

    /// A CAN FD frame with a standard ID and bit-rate switch set.
    pub fn new_fd(id: u32, payload: &[u8]) -> Result<Self, FrameError> {
        Self::build(id, false, true, payload)
    }

    /// A frame with a 29-bit ID (classic or FD).
    pub fn new_extended(id: u32, fd: bool, payload: &[u8]) -> Result<Self, FrameError> {
        Self::build(id, true, fd, payload)
    }

    fn build(id: u32, extended: bool, fd: bool, payload: &[u8]) -> Result<Self, FrameError> {
        let mut f = CanFrame {
            id,
            extended,
            fd,
            brs: fd,
            len: 0,
            data: [0; FD_MAX_LEN],
        };
        if payload.len() > FD_MAX_LEN {
            return Err(FrameError::TooLong);
        }
        f.data[..payload.len()].copy_from_slice(payload);
        f.len = payload.len() as u8;
        f.validate()?;
        Ok(f)
    }

    /// The meaningful payload bytes (`data[..len]`, clamped to the storage size).
    pub fn payload(&self) -> &[u8] {
        let n = (self.len as usize).min(FD_MAX_LEN);
        &self.data[..n]
    }

    /// Checks identifier range and length against the frame format.
    pub fn validate(&self) -> Result<(), FrameError> {
        let id_max = if self.extended {
            EXTENDED_ID_MAX
        } else {
            STANDARD_ID_MAX
        };
        if self.id > id_max {
            return Err(FrameError::IdOutOfRange);
        }
        let len = self.len as usize;
        if self.fd {
            if len > FD_MAX_LEN {
                return Err(FrameError::TooLong);
            }
            if !is_valid_fd_len(len) {
                return Err(FrameError::InvalidFdLength);
            }
        } else if len > CLASSIC_MAX_LEN {
            return Err(FrameError::TooLong);
        }
        Ok(())
    }

    /// The same frame sent as CAN FD (with bit-rate switch): the FD variant of the
    /// protocol carries the identical layouts in FD frames.
    pub fn into_fd(mut self) -> Self {
        self.fd = true;
        self.brs = true;
        self
    }

    /// The same frame as a classic frame. Only meaningful if `len <= 8`.
    pub fn into_classic(mut self) -> Self {
        self.fd = false;
        self.brs = false;
        self
    }
}
