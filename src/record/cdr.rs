//! A minimal CDR (little-endian, XCDR1 as ROS 2 uses) serializer for the
//! standard message types the recorder writes, into a reused buffer.

/// Serializes ROS 2 messages into CDR bytes.
#[derive(Debug, Default)]
pub struct Cdr {
    buf: Vec<u8>,
}

/// Encapsulation header of little-endian plain CDR.
const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

impl Cdr {
    /// Starts a new message.
    pub fn begin(&mut self) -> &mut Self {
        self.buf.clear();
        self.buf.extend_from_slice(&CDR_LE);
        self
    }

    /// The message bytes so far.
    pub fn bytes(&self) -> &[u8] {
        &self.buf
    }

    fn align(&mut self, n: usize) {
        // Alignment counts from the end of the encapsulation header.
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A fixed array of octets (`uint8[N]`: no length, no alignment).
    pub fn octets(&mut self, v: &[u8]) -> &mut Self {
        self.buf.extend_from_slice(v);
        self
    }

    /// A `string`.
    pub fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        self
    }

    /// A `string[]` (of `&str` or `String`: no list of borrows to build).
    pub fn strings<S: AsRef<str>>(&mut self, v: &[S]) -> &mut Self {
        self.u32(v.len() as u32);
        for s in v {
            self.string(s.as_ref());
        }
        self
    }

    /// A `float64[]`.
    pub fn f64s(&mut self, v: &[f64]) -> &mut Self {
        self.u32(v.len() as u32);
        for x in v {
            self.f64(*x);
        }
        self
    }

    /// A `std_msgs/Header` at time `ns`.
    pub fn header(&mut self, ns: u64, frame_id: &str) -> &mut Self {
        self.i32((ns / 1_000_000_000) as i32)
            .u32((ns % 1_000_000_000) as u32)
            .string(frame_id)
    }

    /// A `sensor_msgs/JointState`.
    pub fn joint_state<S: AsRef<str>>(
        &mut self,
        ns: u64,
        names: &[S],
        pos: &[f64],
        vel: &[f64],
        eff: &[f64],
    ) -> &[u8] {
        self.begin()
            .header(ns, FRAME)
            .strings(names)
            .f64s(pos)
            .f64s(vel)
            .f64s(eff);
        self.bytes()
    }

    /// A `std_msgs/Float64MultiArray` with an empty layout.
    pub fn multi_array(&mut self, data: &[f64]) -> &[u8] {
        self.begin().u32(0).u32(0).f64s(data);
        self.bytes()
    }

    /// A `std_msgs/Float64MultiArray` of one dimension named `label` (a
    /// command's joint order, `r_hip,r_knee,l_hip,l_knee`).
    pub fn multi_array_labelled(&mut self, label: &str, data: &[f64]) -> &[u8] {
        let n = data.len() as u32;
        self.begin()
            .u32(1)
            .string(label)
            .u32(n)
            .u32(n)
            .u32(0)
            .f64s(data);
        self.bytes()
    }

    /// A `geometry_msgs/WrenchStamped`.
    pub fn wrench(&mut self, ns: u64, w: &[f64; 6]) -> &[u8] {
        self.begin().header(ns, FRAME);
        for x in w {
            self.f64(*x);
        }
        self.bytes()
    }
}

/// Frame id of every stamped message.
pub const FRAME: &str = "exo";

/// `ros2msg` schema of `sensor_msgs/msg/JointState`, with its dependencies.
pub const JOINT_STATE: &str = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec";
/// `ros2msg` schema of `std_msgs/msg/Float64MultiArray`.
pub const MULTI_ARRAY: &str = "std_msgs/MultiArrayLayout layout\nfloat64[] data\n================================================================================\nMSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n================================================================================\nMSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride";
/// `ros2msg` schema of `geometry_msgs/msg/WrenchStamped`.
pub const WRENCH_STAMPED: &str = "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n================================================================================\nMSG: geometry_msgs/Wrench\nVector3 force\nVector3 torque\n================================================================================\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec";
