//! The names of the standard objects a CiA 402 drive's PDOs and limits
//! use (CiA 301 communication objects, CiA 402 drive profile objects), so
//! that a scan reads as a drive's manual does. CoE's SDO Information
//! service would give each drive's own names, but ethercrab reads only
//! its object lists, not descriptions; vendor objects stay unnamed.

/// Standard objects: index, name. Sorted by index.
const NAMES: &[(u16, &str)] = &[
    (0x1000, "device type"),
    (0x1001, "error register"),
    (0x1008, "device name"),
    (0x1009, "hardware version"),
    (0x100A, "software version"),
    (0x1018, "identity"),
    (0x1C12, "RxPDO assign"),
    (0x1C13, "TxPDO assign"),
    (0x1C32, "output sync manager parameter"),
    (0x1C33, "input sync manager parameter"),
    (0x6007, "abort connection option code"),
    (0x603F, "error code"),
    (0x6040, "controlword"),
    (0x6041, "statusword"),
    (0x605A, "quick stop option code"),
    (0x605B, "shutdown option code"),
    (0x605C, "disable operation option code"),
    (0x605E, "fault reaction option code"),
    (0x6060, "modes of operation"),
    (0x6061, "modes of operation display"),
    (0x6062, "position demand value"),
    (0x6063, "position actual internal value"),
    (0x6064, "position actual value"),
    (0x6069, "velocity sensor actual value"),
    (0x606B, "velocity demand value"),
    (0x606C, "velocity actual value"),
    (0x6071, "target torque"),
    (0x6072, "max torque"),
    (0x6073, "max current"),
    (0x6074, "torque demand"),
    (0x6075, "motor rated current"),
    (0x6076, "motor rated torque"),
    (0x6077, "torque actual value"),
    (0x6078, "current actual value"),
    (0x6079, "DC link circuit voltage"),
    (0x607A, "target position"),
    (0x607C, "home offset"),
    (0x607D, "software position limit"),
    (0x607E, "polarity"),
    (0x6080, "max motor speed"),
    (0x6081, "profile velocity"),
    (0x6083, "profile acceleration"),
    (0x6084, "profile deceleration"),
    (0x6085, "quick stop deceleration"),
    (0x6087, "torque slope"),
    (0x608F, "position encoder resolution"),
    (0x6091, "gear ratio"),
    (0x60A9, "SI unit velocity"),
    (0x60B1, "velocity offset"),
    (0x60B2, "torque offset"),
    (0x60C2, "interpolation time period"),
    (0x60E0, "positive torque limit value"),
    (0x60E1, "negative torque limit value"),
    (0x60F4, "following error actual value"),
    (0x60FD, "digital inputs"),
    (0x60FE, "digital outputs"),
    (0x60FF, "target velocity"),
    (0x6502, "supported drive modes"),
];

/// The standard name of object `index`, if it is one.
pub fn name(index: u16) -> Option<&'static str> {
    NAMES
        .binary_search_by_key(&index, |(i, _)| *i)
        .ok()
        .map(|k| NAMES[k].1)
}

/// How a message names object `index`: its standard name, else "vendor
/// object".
pub fn label(index: u16) -> &'static str {
    name(index).unwrap_or("vendor object")
}
