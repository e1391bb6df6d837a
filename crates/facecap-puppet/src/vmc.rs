//! The VMC protocol (Virtual Motion Capture: OSC messages over UDP, port 39539 by
//! default), which VTuber tools (VSeeFace, VMagicMirror, Warudo, VNyan) and Unity's EVMC4U
//! receive: per frame one bundle with `/VMC/Ext/Blend/Val name value` for every
//! blendshape, then `/VMC/Ext/Blend/Apply`, and the head's rotation as
//! `/VMC/Ext/Bone/Pos "Head" px py pz qx qy qz qw`. Blendshape names are ARKit's (what the
//! receivers' "perfect sync" maps), the rotation in Unity's left-handed axes (x right, y
//! up, z away from the viewer: facecap's z and the quaternion's x and y negated), the
//! position 0 (the landmarks carry no metric head position). OSC encoding is the `rosc`
//! crate's.

use std::net::{ToSocketAddrs, UdpSocket};

use nalgebra::UnitQuaternion;
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

use crate::PuppetError;

/// The VMC receivers' default port.
pub const DEFAULT_PORT: u16 = 39539;

/// One frame as a VMC bundle: the blendshape values of `names`, the apply message and
/// the head rotation (facecap's axes, converted to Unity's).
pub fn frame_packet(names: &[String], weights: &[f64], head: &UnitQuaternion<f64>) -> OscPacket {
    let mut content: Vec<OscPacket> = names
        .iter()
        .zip(weights)
        .map(|(n, &w)| {
            OscPacket::Message(OscMessage {
                addr: "/VMC/Ext/Blend/Val".into(),
                args: vec![OscType::String(n.clone()), OscType::Float(w as f32)],
            })
        })
        .collect();
    content.push(OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/Blend/Apply".into(),
        args: Vec::new(),
    }));
    let q = head.coords;
    content.push(OscPacket::Message(OscMessage {
        addr: "/VMC/Ext/Bone/Pos".into(),
        args: vec![
            OscType::String("Head".into()),
            OscType::Float(0.0),
            OscType::Float(0.0),
            OscType::Float(0.0),
            OscType::Float(-q.x as f32),
            OscType::Float(-q.y as f32),
            OscType::Float(q.z as f32),
            OscType::Float(q.w as f32),
        ],
    }));
    OscPacket::Bundle(OscBundle {
        // "Immediately" (OSC 1.0).
        timetag: OscTime {
            seconds: 0,
            fractional: 1,
        },
        content,
    })
}

/// Sends VMC bundles to one receiver.
#[derive(Debug)]
pub struct VmcSender {
    socket: UdpSocket,
}

impl VmcSender {
    /// A sender to `address` (`host:port`, or a host alone for [`DEFAULT_PORT`]).
    pub fn connect(address: &str) -> Result<VmcSender, PuppetError> {
        let with_port = if address
            .rsplit_once(':')
            .is_some_and(|(_, p)| p.parse::<u16>().is_ok())
        {
            address.to_string()
        } else {
            format!("{address}:{DEFAULT_PORT}")
        };
        let bad =
            |e: std::io::Error| PuppetError::Invalid(format!("VMC receiver {with_port}: {e}"));
        let target = with_port
            .to_socket_addrs()
            .map_err(bad)?
            .next()
            .ok_or_else(|| PuppetError::Invalid(format!("VMC receiver {with_port}: no address")))?;
        let local = if target.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        };
        let socket = UdpSocket::bind(local).map_err(bad)?;
        socket.connect(target).map_err(bad)?;
        Ok(VmcSender { socket })
    }

    /// Sends one frame ([`frame_packet`]). A receiver that is not listening is not an
    /// error (UDP: the next frame tries again).
    pub fn send(
        &self,
        names: &[String],
        weights: &[f64],
        head: &UnitQuaternion<f64>,
    ) -> Result<(), PuppetError> {
        let bytes = rosc::encoder::encode(&frame_packet(names, weights, head))
            .map_err(|e| PuppetError::Invalid(format!("VMC packet: {e:?}")))?;
        match self.socket.send(&bytes) {
            Ok(_) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => Ok(()),
            Err(e) => Err(PuppetError::Invalid(format!("VMC send: {e}"))),
        }
    }
}
