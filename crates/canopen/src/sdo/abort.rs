//! SDO abort codes (CiA 301 table 22) and what they mean.

/// An SDO abort code (CiA 301 table 22). Any value decodes; the constants are the
/// defined ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SdoAbortCode(pub u32);

impl SdoAbortCode {
    /// Toggle bit not alternated.
    pub const TOGGLE_BIT: SdoAbortCode = SdoAbortCode(0x0503_0000);
    /// SDO protocol timed out.
    pub const TIMEOUT: SdoAbortCode = SdoAbortCode(0x0504_0000);
    /// Client/server command specifier not valid or unknown.
    pub const COMMAND_SPECIFIER: SdoAbortCode = SdoAbortCode(0x0504_0001);
    /// Out of memory.
    pub const OUT_OF_MEMORY: SdoAbortCode = SdoAbortCode(0x0504_0005);
    /// Unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: SdoAbortCode = SdoAbortCode(0x0601_0000);
    /// Attempt to read a write-only object.
    pub const WRITE_ONLY: SdoAbortCode = SdoAbortCode(0x0601_0001);
    /// Attempt to write a read-only object.
    pub const READ_ONLY: SdoAbortCode = SdoAbortCode(0x0601_0002);
    /// Object does not exist in the object dictionary.
    pub const NO_OBJECT: SdoAbortCode = SdoAbortCode(0x0602_0000);
    /// Object cannot be mapped to the PDO.
    pub const NOT_MAPPABLE: SdoAbortCode = SdoAbortCode(0x0604_0041);
    /// The number and length of the objects to be mapped would exceed the PDO length.
    pub const PDO_TOO_LONG: SdoAbortCode = SdoAbortCode(0x0604_0042);
    /// General parameter incompatibility.
    pub const PARAMETER_INCOMPATIBLE: SdoAbortCode = SdoAbortCode(0x0604_0043);
    /// Access failed due to a hardware error.
    pub const HARDWARE: SdoAbortCode = SdoAbortCode(0x0606_0000);
    /// Data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: SdoAbortCode = SdoAbortCode(0x0607_0010);
    /// Length of service parameter too high.
    pub const LENGTH_TOO_HIGH: SdoAbortCode = SdoAbortCode(0x0607_0012);
    /// Length of service parameter too low.
    pub const LENGTH_TOO_LOW: SdoAbortCode = SdoAbortCode(0x0607_0013);
    /// Sub-index does not exist.
    pub const NO_SUBINDEX: SdoAbortCode = SdoAbortCode(0x0609_0011);
    /// Invalid value for parameter (download only).
    pub const INVALID_VALUE: SdoAbortCode = SdoAbortCode(0x0609_0030);
    /// Value of parameter written too high.
    pub const VALUE_TOO_HIGH: SdoAbortCode = SdoAbortCode(0x0609_0031);
    /// Value of parameter written too low.
    pub const VALUE_TOO_LOW: SdoAbortCode = SdoAbortCode(0x0609_0032);
    /// General error.
    pub const GENERAL: SdoAbortCode = SdoAbortCode(0x0800_0000);
    /// Data cannot be transferred or stored to the application.
    pub const DATA_TRANSFER: SdoAbortCode = SdoAbortCode(0x0800_0020);
    /// ... because of local control.
    pub const LOCAL_CONTROL: SdoAbortCode = SdoAbortCode(0x0800_0021);
    /// ... because of the present device state.
    pub const DEVICE_STATE: SdoAbortCode = SdoAbortCode(0x0800_0022);

    /// The CiA 301 text of a defined code (for error messages).
    pub const fn description(self) -> &'static str {
        match self.0 {
            0x0503_0000 => "toggle bit not alternated",
            0x0504_0000 => "SDO protocol timed out",
            0x0504_0001 => "command specifier not valid or unknown",
            0x0504_0005 => "out of memory",
            0x0601_0000 => "unsupported access to an object",
            0x0601_0001 => "attempt to read a write-only object",
            0x0601_0002 => "attempt to write a read-only object",
            0x0602_0000 => "object does not exist in the object dictionary",
            0x0604_0041 => "object cannot be mapped to the PDO",
            0x0604_0042 => "mapped objects would exceed the PDO length",
            0x0604_0043 => "general parameter incompatibility",
            0x0606_0000 => "access failed due to a hardware error",
            0x0607_0010 => "data type or length does not match",
            0x0607_0012 => "data too long",
            0x0607_0013 => "data too short",
            0x0609_0011 => "sub-index does not exist",
            0x0609_0030 => "invalid value for parameter",
            0x0609_0031 => "value too high",
            0x0609_0032 => "value too low",
            0x0800_0000 => "general error",
            0x0800_0020 => "data cannot be transferred or stored",
            0x0800_0021 => "data cannot be transferred or stored (local control)",
            0x0800_0022 => "data cannot be transferred or stored in the present device state",
            _ => "abort code not defined by CiA 301",
        }
    }
}

impl core::fmt::Display for SdoAbortCode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "SDO abort 0x{:08X} ({})", self.0, self.description())
    }
}
