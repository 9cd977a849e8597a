//! A small TraCI client: SUMO's binary control protocol over TCP.
//!
//! Messages are `[u32 total length][command]…`, each command
//! `[u8 length][u8 id][content]` (or `[0][u32 length][id]…` when longer than
//! 255 bytes), big-endian, strings as `[u32 length][bytes]`. Every command is
//! answered by a status `[len][id][u8 result][string description]`, followed
//! by data for queries and subscriptions. The constants are those of SUMO's
//! `tools/traci/constants.py`.
//!
//! Speed comes from subscriptions: values subscribed once arrive with every
//! simulation step in the same round trip.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Command ids.
pub mod cmd {
    /// Get the API version.
    pub const GET_VERSION: u8 = 0x00;
    /// Advance the simulation.
    pub const SIM_STEP: u8 = 0x02;
    /// Close the connection (and SUMO).
    pub const CLOSE: u8 = 0x7f;
    /// Subscribe to variables of a vehicle.
    pub const SUBSCRIBE_VEHICLE_VARIABLE: u8 = 0xd4;
    /// Its response.
    pub const RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE: u8 = 0xe4;
    /// Subscribe to simulation variables.
    pub const SUBSCRIBE_SIM_VARIABLE: u8 = 0xdb;
    /// Its response.
    pub const RESPONSE_SUBSCRIBE_SIM_VARIABLE: u8 = 0xeb;
    /// Set a vehicle variable.
    pub const SET_VEHICLE_VARIABLE: u8 = 0xc4;
    /// The vehicle domain (of a context subscription).
    pub const GET_VEHICLE_VARIABLE: u8 = 0xa4;
    /// Subscribe to a context of the simulation: with the empty object id,
    /// every object of the domain, wherever it is.
    pub const SUBSCRIBE_SIM_CONTEXT: u8 = 0x8b;
    /// Its response.
    pub const RESPONSE_SUBSCRIBE_SIM_CONTEXT: u8 = 0x9b;
}

/// Variable ids.
pub mod var {
    /// Vehicle speed (double, m/s).
    pub const SPEED: u8 = 0x40;
    /// Vehicle position (2D).
    pub const POSITION: u8 = 0x42;
    /// Edge id (string).
    pub const ROAD_ID: u8 = 0x50;
    /// Lane index (int), 0 = rightmost.
    pub const LANE_INDEX: u8 = 0x52;
    /// Position along the lane (double, m).
    pub const LANE_POSITION: u8 = 0x56;
    /// Simulation time (double, s).
    pub const TIME: u8 = 0x66;
    /// Vehicles that departed in the last step (string list).
    pub const DEPARTED_IDS: u8 = 0x74;
    /// Vehicles that started teleporting in the last step.
    pub const TELEPORT_STARTING_IDS: u8 = 0x76;
    /// Vehicles that arrived in the last step.
    pub const ARRIVED_IDS: u8 = 0x7a;
    /// Vehicles in a collision in the last step.
    pub const COLLIDING_IDS: u8 = 0x81;
    /// Change lane (set command).
    pub const CHANGE_LANE: u8 = 0x13;
    /// Lane-change mode bits (set command, integer).
    pub const LANE_CHANGE_MODE: u8 = 0xb6;
}

const TYPE_POSITION_2D: u8 = 0x01;
const TYPE_UBYTE: u8 = 0x07;
const TYPE_BYTE: u8 = 0x08;
const TYPE_INTEGER: u8 = 0x09;
const TYPE_DOUBLE: u8 = 0x0b;
const TYPE_STRING: u8 = 0x0c;
const TYPE_STRINGLIST: u8 = 0x0e;
const TYPE_COMPOUND: u8 = 0x0f;
const TYPE_DOUBLELIST: u8 = 0x10;

/// A value as TraCI types it.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// An integer.
    Int(i32),
    /// A double.
    Double(f64),
    /// A string.
    Str(String),
    /// A list of strings.
    StrList(Vec<String>),
    /// A 2D position.
    Position(f64, f64),
    /// A byte.
    Byte(i8),
    /// An unsigned byte.
    UByte(u8),
    /// A list of doubles.
    DoubleList(Vec<f64>),
}

impl Value {
    /// The double, if it is one.
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Double(x) => Some(x),
            _ => None,
        }
    }
    /// The integer, if it is one.
    pub fn as_i32(&self) -> Option<i32> {
        match *self {
            Value::Int(x) => Some(x),
            _ => None,
        }
    }
    /// The 2D position, if it is one.
    pub fn as_position(&self) -> Option<(f64, f64)> {
        match *self {
            Value::Position(x, y) => Some((x, y)),
            _ => None,
        }
    }
    /// The string list, if it is one.
    pub fn as_str_list(&self) -> Option<&[String]> {
        match self {
            Value::StrList(v) => Some(v),
            _ => None,
        }
    }
    /// The string, if it is one.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }
}

/// One object's subscribed values after a step.
#[derive(Clone, Debug, PartialEq)]
pub struct Subscription {
    /// Response command id (which domain).
    pub response: u8,
    /// Object id (vehicle id; empty for the simulation).
    pub id: String,
    /// (variable id, value).
    pub values: Vec<(u8, Value)>,
}

impl Subscription {
    /// The value of variable `var`.
    pub fn get(&self, var: u8) -> Option<&Value> {
        self.values.iter().find(|(v, _)| *v == var).map(|(_, x)| x)
    }
}

/// What went wrong talking to SUMO.
#[derive(Debug, thiserror::Error)]
pub enum TraciError {
    /// The socket failed.
    Io(#[from] std::io::Error),
    /// SUMO answered a command with an error.
    Command {
        /// The command id.
        command: u8,
        /// SUMO's description.
        message: String,
    },
    /// The bytes do not follow the protocol.
    Protocol(String),
}

impl std::fmt::Display for TraciError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TraciError::Io(_) => write!(f, "the TraCI connection to SUMO failed"),
            TraciError::Command { command, message } => {
                write!(f, "SUMO refused TraCI command {command:#04x}: {message}")
            }
            TraciError::Protocol(s) => write!(f, "TraCI protocol error: {s}"),
        }
    }
}

/// A reader over a response.
struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], TraciError> {
        if self.at + n > self.b.len() {
            return Err(TraciError::Protocol(format!(
                "response ends after {} bytes, {n} more expected",
                self.b.len()
            )));
        }
        let b: &'a [u8] = self.b;
        let s = &b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, TraciError> {
        Ok(self.take(1)?[0])
    }
    fn i32(&mut self) -> Result<i32, TraciError> {
        let s = self.take(4)?;
        Ok(i32::from_be_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn f64(&mut self) -> Result<f64, TraciError> {
        let s = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(f64::from_be_bytes(a))
    }
    /// A string, borrowed from the response.
    fn str(&mut self) -> Result<&'a str, TraciError> {
        let n = self.i32()?;
        if n < 0 {
            return Err(TraciError::Protocol(format!("negative string length {n}")));
        }
        let s = self.take(n as usize)?;
        std::str::from_utf8(s).map_err(|_| TraciError::Protocol("string is not UTF-8".into()))
    }
    fn string(&mut self) -> Result<String, TraciError> {
        let n = self.i32()?;
        if n < 0 {
            return Err(TraciError::Protocol(format!("negative string length {n}")));
        }
        let s = self.take(n as usize)?;
        String::from_utf8(s.to_vec())
            .map_err(|_| TraciError::Protocol("string is not UTF-8".into()))
    }
    fn value(&mut self) -> Result<Value, TraciError> {
        Ok(match self.u8()? {
            TYPE_INTEGER => Value::Int(self.i32()?),
            TYPE_DOUBLE => Value::Double(self.f64()?),
            TYPE_STRING => Value::Str(self.string()?),
            TYPE_STRINGLIST => {
                let n = self.i32()?.max(0);
                Value::StrList((0..n).map(|_| self.string()).collect::<Result<_, _>>()?)
            }
            TYPE_POSITION_2D => Value::Position(self.f64()?, self.f64()?),
            TYPE_BYTE => Value::Byte(self.u8()? as i8),
            TYPE_UBYTE => Value::UByte(self.u8()?),
            TYPE_DOUBLELIST => {
                let n = self.i32()?.max(0);
                Value::DoubleList((0..n).map(|_| self.f64()).collect::<Result<_, _>>()?)
            }
            t => {
                return Err(TraciError::Protocol(format!(
                    "value type {t:#04x} not supported"
                )));
            }
        })
    }
    /// A command header: returns (command id, end offset).
    fn command(&mut self) -> Result<(u8, usize), TraciError> {
        let start = self.at;
        let mut len = self.u8()? as usize;
        if len == 0 {
            len = self.i32()? as usize;
        }
        let id = self.u8()?;
        Ok((id, start + len))
    }
    /// A status response for `command`.
    fn status(&mut self, command: u8) -> Result<(), TraciError> {
        let (id, _) = self.command()?;
        let result = self.u8()?;
        let message = self.string()?;
        if id != command {
            return Err(TraciError::Protocol(format!(
                "status for command {id:#04x}, expected {command:#04x}"
            )));
        }
        if result != 0 {
            return Err(TraciError::Command { command, message });
        }
        Ok(())
    }
    /// The variables of one object, after its count: `n` (variable, status,
    /// value) triples into `values` (cleared first); those SUMO could not
    /// answer are left out.
    fn variables_into(
        &mut self,
        n: usize,
        values: &mut Vec<(u8, Value)>,
    ) -> Result<(), TraciError> {
        values.clear();
        for _ in 0..n {
            let v = self.u8()?;
            let status = self.u8()?;
            let value = self.value()?;
            if status == 0 {
                values.push((v, value));
            }
        }
        Ok(())
    }

    /// One subscription response: hands each object (one for a variable
    /// subscription, one per object in a context) to `visit` as (response
    /// id, object id, values), without allocating per object.
    fn subscription_visit(
        &mut self,
        values: &mut Vec<(u8, Value)>,
        visit: &mut impl FnMut(u8, &str, &[(u8, Value)]),
    ) -> Result<(), TraciError> {
        let (response, end) = self.command()?;
        let id = self.str()?;
        match response {
            0xe0..=0xef => {
                let n = self.u8()? as usize;
                self.variables_into(n, values)?;
                visit(response, id, values);
            }
            0x90..=0x9f => {
                let _domain = self.u8()?;
                let n = self.u8()? as usize;
                let objects = self.i32()?;
                for _ in 0..objects.max(0) {
                    let id = self.str()?;
                    self.variables_into(n, values)?;
                    visit(response, id, values);
                }
            }
            r => {
                return Err(TraciError::Protocol(format!(
                    "response {r:#04x} is not a subscription response"
                )));
            }
        }
        if self.at != end {
            return Err(TraciError::Protocol(
                "subscription response length mismatch".into(),
            ));
        }
        Ok(())
    }

    /// One subscription response, appended to `out`: a variable
    /// subscription gives one entry, a context subscription one entry per
    /// object in the context (with the context's response id).
    fn subscription_into(&mut self, out: &mut Vec<Subscription>) -> Result<(), TraciError> {
        let mut values = Vec::new();
        self.subscription_visit(&mut values, &mut |response, id, values| {
            out.push(Subscription {
                response,
                id: id.to_string(),
                values: values.to_vec(),
            })
        })
    }
}

/// A connection to a running SUMO.
#[derive(Debug)]
pub struct Client {
    stream: TcpStream,
    out: Vec<u8>,
    inbuf: Vec<u8>,
    /// Reused by [`Client::step_visit`] for each object's values.
    values: Vec<(u8, Value)>,
}

fn put_string(b: &mut Vec<u8>, s: &str) {
    b.extend_from_slice(&(s.len() as u32).to_be_bytes());
    b.extend_from_slice(s.as_bytes());
}

/// How many times [`Client::launch`] starts SUMO on a fresh port when the
/// connection fails before its version handshake.
pub const LAUNCH_ATTEMPTS: u32 = 3;

/// Why one launch failed: worth another port, or not.
enum Launch {
    Retry(TraciError),
    Fatal(TraciError),
}

/// How long a read or write on the TraCI socket may block before the run
/// fails (a control period is a few SUMO steps: well under a second here).
pub const READ_TIMEOUT: Duration = Duration::from_secs(120);

impl Client {
    /// Connects to SUMO on `127.0.0.1:port`, retrying until `timeout`.
    pub fn connect(port: u16, timeout: Duration) -> Result<Client, TraciError> {
        let started = Instant::now();
        loop {
            match Self::connect_once(port) {
                Ok(c) => return Ok(c),
                Err(_) if started.elapsed() < timeout => {
                    std::thread::sleep(Duration::from_millis(20));
                }
                Err(e) => return Err(TraciError::Io(e)),
            }
        }
    }

    /// One connection attempt to `127.0.0.1:port`.
    fn connect_once(port: u16) -> std::io::Result<Client> {
        let stream = TcpStream::connect(("127.0.0.1", port))?;
        stream.set_nodelay(true)?;
        // A SUMO that hangs must not hang the run.
        stream.set_read_timeout(Some(READ_TIMEOUT))?;
        stream.set_write_timeout(Some(READ_TIMEOUT))?;
        Ok(Client {
            stream,
            out: Vec::new(),
            inbuf: Vec::new(),
            values: Vec::new(),
        })
    }

    /// Starts `sumo` with `args` (plus `--remote-port`), its messages going
    /// to the file `log` (SUMO blocks when nobody reads a pipe), connects to
    /// it and checks the connection with a version handshake.
    ///
    /// The port is one the OS reports free, but nothing reserves it until
    /// SUMO binds it, so two launches at once (two `--jobs`, or another
    /// process) can be handed the same port: both clients then connect to
    /// the one SUMO that bound it, which accepts one and resets the other.
    /// Launches in this process are therefore serialised until the
    /// handshake has passed (then the port is held by an open connection
    /// and the OS hands it to no one else), and a launch whose connection
    /// fails before the handshake is retried on a fresh port, up to
    /// [`LAUNCH_ATTEMPTS`] times. A SUMO that exits before it listens fails
    /// the launch at once, not after the connect timeout.
    pub fn launch(sumo: &Path, args: &[&str], log: &Path) -> Result<(Child, Client), TraciError> {
        static LAUNCHING: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _serial = LAUNCHING.lock().unwrap_or_else(|e| e.into_inner());
        let mut attempt = 1;
        loop {
            match Self::launch_once(sumo, args, log) {
                Ok(pair) => return Ok(pair),
                Err(Launch::Retry(_)) if attempt < LAUNCH_ATTEMPTS => attempt += 1,
                Err(Launch::Retry(e) | Launch::Fatal(e)) => return Err(e),
            }
        }
    }

    fn launch_once(sumo: &Path, args: &[&str], log: &Path) -> Result<(Child, Client), Launch> {
        let fatal = |e: std::io::Error| Launch::Fatal(TraciError::Io(e));
        // Ask the OS for a free port.
        let port = std::net::TcpListener::bind(("127.0.0.1", 0))
            .and_then(|l| l.local_addr())
            .map_err(fatal)?
            .port();
        let mut child = super::sumo::own_group(&mut Command::new(sumo))
            .args(args)
            .args(["--remote-port", &port.to_string()])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::from(std::fs::File::create(log).map_err(fatal)?))
            .spawn()
            .map_err(fatal)?;
        let connected = Self::connect_to_child(port, &mut child, Duration::from_secs(20))
            .and_then(|mut c| c.version().map(|_| c).map_err(Launch::Retry));
        match connected {
            Ok(client) => Ok((child, client)),
            Err(e) => {
                super::sumo::kill_tree(&mut child);
                Err(e)
            }
        }
    }

    /// [`Client::connect`], giving up as soon as `child` has exited.
    fn connect_to_child(port: u16, child: &mut Child, timeout: Duration) -> Result<Client, Launch> {
        let started = Instant::now();
        loop {
            match Self::connect_once(port) {
                Ok(c) => return Ok(c),
                Err(e) => {
                    if let Ok(Some(status)) = child.try_wait() {
                        return Err(Launch::Fatal(TraciError::Protocol(format!(
                            "SUMO exited ({status}) before it accepted the TraCI connection; \
                             its messages are in the run's sumo.log"
                        ))));
                    }
                    if started.elapsed() >= timeout {
                        return Err(Launch::Retry(TraciError::Io(e)));
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
        }
    }

    /// Sends one command and returns the raw response message.
    fn request(&mut self, id: u8, content: &[u8]) -> Result<Vec<u8>, TraciError> {
        self.out.clear();
        let cmd_len = 2 + content.len();
        let total = 4 + if cmd_len <= 255 { cmd_len } else { cmd_len + 4 };
        self.out.extend_from_slice(&(total as u32).to_be_bytes());
        if cmd_len <= 255 {
            self.out.push(cmd_len as u8);
        } else {
            self.out.push(0);
            self.out
                .extend_from_slice(&((cmd_len + 4) as u32).to_be_bytes());
        }
        self.out.push(id);
        self.out.extend_from_slice(content);
        self.stream.write_all(&self.out)?;
        let mut len = [0u8; 4];
        self.stream.read_exact(&mut len)?;
        let n = u32::from_be_bytes(len) as usize;
        if n < 4 {
            return Err(TraciError::Protocol(format!("message length {n}")));
        }
        self.inbuf.resize(n - 4, 0);
        self.stream.read_exact(&mut self.inbuf)?;
        Ok(std::mem::take(&mut self.inbuf))
    }

    /// The TraCI API version and SUMO's version string.
    pub fn version(&mut self) -> Result<(i32, String), TraciError> {
        let resp = self.request(cmd::GET_VERSION, &[])?;
        let mut r = Reader { b: &resp, at: 0 };
        r.status(cmd::GET_VERSION)?;
        let (id, _) = r.command()?;
        if id != cmd::GET_VERSION {
            return Err(TraciError::Protocol(format!("version response {id:#04x}")));
        }
        let api = r.i32()?;
        let name = r.string()?;
        self.inbuf = resp;
        Ok((api, name))
    }

    /// Advances to `time` (0 = one step) and returns every subscription's
    /// values: one round trip.
    pub fn step(&mut self, time: f64) -> Result<Vec<Subscription>, TraciError> {
        let resp = self.request(cmd::SIM_STEP, &time.to_be_bytes())?;
        let mut r = Reader { b: &resp, at: 0 };
        r.status(cmd::SIM_STEP)?;
        let n = r.i32()?;
        let mut subs = Vec::with_capacity(n.max(0) as usize);
        for _ in 0..n.max(0) {
            r.subscription_into(&mut subs)?;
        }
        self.inbuf = resp;
        Ok(subs)
    }

    /// Like [`Client::step`], but hands every subscribed object to `visit`
    /// as (response id, object id, values) straight from the response
    /// buffer: no allocation per object, for the controller's every-step
    /// read of all vehicles.
    pub fn step_visit(
        &mut self,
        time: f64,
        mut visit: impl FnMut(u8, &str, &[(u8, Value)]),
    ) -> Result<(), TraciError> {
        let resp = self.request(cmd::SIM_STEP, &time.to_be_bytes())?;
        let mut r = Reader { b: &resp, at: 0 };
        r.status(cmd::SIM_STEP)?;
        let n = r.i32()?;
        let mut values = std::mem::take(&mut self.values);
        let mut result = Ok(());
        for _ in 0..n.max(0) {
            result = r.subscription_visit(&mut values, &mut visit);
            if result.is_err() {
                break;
            }
        }
        self.values = values;
        self.inbuf = resp;
        result
    }

    fn subscribe(
        &mut self,
        command: u8,
        id: &str,
        vars: &[u8],
    ) -> Result<Subscription, TraciError> {
        let mut c = Vec::new();
        c.extend_from_slice(&0f64.to_be_bytes()); // begin
        c.extend_from_slice(&1e300f64.to_be_bytes()); // end: never
        put_string(&mut c, id);
        c.push(vars.len() as u8);
        c.extend_from_slice(vars);
        let resp = self.request(command, &c)?;
        let mut r = Reader { b: &resp, at: 0 };
        r.status(command)?;
        let mut s = Vec::with_capacity(1);
        r.subscription_into(&mut s)?;
        self.inbuf = resp;
        s.pop()
            .ok_or_else(|| TraciError::Protocol("empty subscription response".into()))
    }

    /// Subscribes to variables `vars` of every vehicle in the simulation,
    /// with one context subscription: each step then returns one entry per
    /// vehicle (response [`cmd::RESPONSE_SUBSCRIBE_SIM_CONTEXT`]).
    pub fn subscribe_all_vehicles(&mut self, vars: &[u8]) -> Result<(), TraciError> {
        let mut c = Vec::new();
        c.extend_from_slice(&0f64.to_be_bytes()); // begin
        c.extend_from_slice(&1e300f64.to_be_bytes()); // end: never
        put_string(&mut c, "");
        c.push(cmd::GET_VEHICLE_VARIABLE);
        c.extend_from_slice(&1e9f64.to_be_bytes()); // range (ignored for the simulation)
        c.push(vars.len() as u8);
        c.extend_from_slice(vars);
        let resp = self.request(cmd::SUBSCRIBE_SIM_CONTEXT, &c)?;
        let mut r = Reader { b: &resp, at: 0 };
        r.status(cmd::SUBSCRIBE_SIM_CONTEXT)?;
        let mut s = Vec::new();
        r.subscription_into(&mut s)?;
        self.inbuf = resp;
        Ok(())
    }

    /// Subscribes to simulation variables (e.g. [`var::DEPARTED_IDS`]).
    pub fn subscribe_simulation(&mut self, vars: &[u8]) -> Result<Subscription, TraciError> {
        self.subscribe(cmd::SUBSCRIBE_SIM_VARIABLE, "", vars)
    }

    /// Subscribes to variables of vehicle `id` (until it leaves).
    pub fn subscribe_vehicle(&mut self, id: &str, vars: &[u8]) -> Result<Subscription, TraciError> {
        self.subscribe(cmd::SUBSCRIBE_VEHICLE_VARIABLE, id, vars)
    }

    /// Asks vehicle `id` to change to lane `lane` (0 = rightmost) and stay
    /// there for `duration` seconds.
    pub fn change_lane(&mut self, id: &str, lane: i8, duration: f64) -> Result<(), TraciError> {
        let mut c = vec![var::CHANGE_LANE];
        put_string(&mut c, id);
        c.push(TYPE_COMPOUND);
        c.extend_from_slice(&2i32.to_be_bytes());
        c.push(TYPE_BYTE);
        c.push(lane as u8);
        c.push(TYPE_DOUBLE);
        c.extend_from_slice(&duration.to_be_bytes());
        let resp = self.request(cmd::SET_VEHICLE_VARIABLE, &c)?;
        let mut r = Reader { b: &resp, at: 0 };
        r.status(cmd::SET_VEHICLE_VARIABLE)?;
        self.inbuf = resp;
        Ok(())
    }

    /// Sets vehicle `id`'s lane-change mode (SUMO's bit field; 1621 is the
    /// default, 1620 the same without strategic changes).
    pub fn set_lane_change_mode(&mut self, id: &str, mode: i32) -> Result<(), TraciError> {
        let mut c = vec![var::LANE_CHANGE_MODE];
        put_string(&mut c, id);
        c.push(TYPE_INTEGER);
        c.extend_from_slice(&mode.to_be_bytes());
        let resp = self.request(cmd::SET_VEHICLE_VARIABLE, &c)?;
        let mut r = Reader { b: &resp, at: 0 };
        r.status(cmd::SET_VEHICLE_VARIABLE)?;
        self.inbuf = resp;
        Ok(())
    }

    /// Ends the simulation and the connection.
    pub fn close(mut self) -> Result<(), TraciError> {
        let resp = self.request(cmd::CLOSE, &[])?;
        let mut r = Reader { b: &resp, at: 0 };
        r.status(cmd::CLOSE)
    }
}
