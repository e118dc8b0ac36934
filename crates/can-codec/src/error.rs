/// A field whose value is outside its documented range (or a reserved bit that is set).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Field {
    /// Drive state code (valid 0..=4).
    DriveState,
    /// Host state code (valid 0..=3).
    HostState,
    /// Right roller velocity (|v| <= 100 rad/s, raw |v| <= 1_000_000).
    VelocityRight,
    /// Left roller velocity.
    VelocityLeft,
    /// Roller velocity given as SI value is not finite or out of range.
    Velocity,
    /// Measured moment given as SI value is not finite or out of range.
    Moment,
    /// Drive control bits: a reserved bit is set.
    ControlBits,
    /// Drive config watchdog timeout (valid 1..=1000 ms).
    WatchdogMs,
    /// Drive config quick-stop deceleration (raw 0 invalid).
    QuickStopDecel,
    /// Drive config velocity limit (valid 1..=10_000 raw, i.e. <= 100 rad/s).
    VelocityLimit,
    /// Drive config target mask: reserved bits set or no target.
    ConfigTarget,
    /// Fault flags: a reserved bit is set.
    FaultFlags,
    /// A reserved bit or byte that must be zero is not.
    Reserved,
}

/// Why a frame was rejected by [`crate::Message::decode`] (or a typed `decode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DecodeError {
    /// The identifier is not part of the protocol.
    UnknownId {
        /// Received identifier.
        id: u32,
    },
    /// A typed decoder was given a frame of another message.
    WrongId {
        /// Identifier(s) the decoder expects (first of them).
        expected: u16,
        /// Received identifier.
        got: u32,
    },
    /// Extended (29-bit) identifier: the protocol uses 11-bit IDs only.
    ExtendedId,
    /// Payload length differs from the message's fixed length.
    WrongLength {
        /// Identifier.
        id: u16,
        /// Length the message requires.
        expected: u8,
        /// Received length.
        got: u8,
    },
    /// CRC mismatch (corrupted frame or frame sent on the wrong ID).
    Crc {
        /// Identifier.
        id: u16,
        /// CRC computed over the received frame.
        computed: u8,
        /// CRC byte carried by the frame.
        received: u8,
    },
    /// A field is out of range.
    OutOfRange {
        /// Identifier.
        id: u16,
        /// Offending field.
        field: Field,
    },
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            DecodeError::UnknownId { id } => write!(f, "unknown CAN id 0x{id:03X}"),
            DecodeError::WrongId { expected, got } => {
                write!(f, "wrong CAN id 0x{got:03X} (expected 0x{expected:03X})")
            }
            DecodeError::ExtendedId => f.write_str("extended CAN id (protocol uses 11-bit ids)"),
            DecodeError::WrongLength { id, expected, got } => {
                write!(f, "id 0x{id:03X}: length {got}, expected {expected}")
            }
            DecodeError::Crc {
                id,
                computed,
                received,
            } => write!(
                f,
                "id 0x{id:03X}: CRC mismatch (computed 0x{computed:02X}, frame 0x{received:02X})"
            ),
            DecodeError::OutOfRange { id, field } => {
                write!(f, "id 0x{id:03X}: field {field:?} out of range")
            }
        }
    }
}

/// Why a message cannot be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EncodeError {
    /// A field is out of its documented range (or a reserved bit is set).
    OutOfRange(Field),
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::OutOfRange(field) => write!(f, "field {field:?} out of range"),
        }
    }
}
