//! The VMC protocol (Virtual Motion Capture: OSC messages over UDP, port 39539 by
//! default), which VTuber tools (VSeeFace, VMagicMirror, Warudo, VNyan) and Unity's EVMC4U
//! receive: per frame one bundle with `/VMC/Ext/Blend/Val name value` for every
//! blendshape, then `/VMC/Ext/Blend/Apply`, and the head's rotation as
//! `/VMC/Ext/Bone/Pos "Head" px py pz qx qy qz qw`. Blendshape names are ARKit's (what the
//! receivers' "perfect sync" maps), the rotation in the avatar's own Unity axes
//! (left-handed: +z the way the avatar faces, +x its right, y up; facecap's x, the
//! subject's left as the viewer sees it, is negated, so the quaternion's y and z are: a
//! nod down is a positive turn about Unity's x, as for any Unity object), the position 0 (the landmarks carry no metric head position). OSC encoding is the `rosc`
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
            OscType::Float(q.x as f32),
            OscType::Float(-q.y as f32),
            OscType::Float(-q.z as f32),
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
        // A bare address (IPv6 too: "::1") or host gets the default port.
        let with_port = match address.parse::<std::net::IpAddr>() {
            Ok(ip) => std::net::SocketAddr::new(ip, DEFAULT_PORT).to_string(),
            Err(_)
                if address
                    .rsplit_once(':')
                    .is_some_and(|(_, p)| p.parse::<u16>().is_ok()) =>
            {
                address.to_string()
            }
            Err(_) => format!("{address}:{DEFAULT_PORT}"),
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

#[cfg(test)]
mod tests {
    use super::*;

    fn head_of(packet: &OscPacket) -> [f32; 4] {
        let OscPacket::Bundle(b) = packet else {
            panic!("not a bundle")
        };
        let Some(OscPacket::Message(m)) = b.content.last() else {
            panic!("no message")
        };
        assert_eq!(m.addr, "/VMC/Ext/Bone/Pos");
        let f: Vec<f32> = m.args[4..]
            .iter()
            .map(|a| match a {
                OscType::Float(v) => *v,
                a => panic!("{a:?}"),
            })
            .collect();
        [f[0], f[1], f[2], f[3]]
    }

    #[test]
    fn a_nod_down_is_a_positive_turn_about_unitys_x_and_a_turn_to_the_left_a_negative_y() {
        use nalgebra::Vector3;
        // facecap: positive pitch tips the face down (+z towards -y).
        let nod = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3);
        let q = head_of(&frame_packet(&[], &[], &nod));
        assert!(
            q[0] > 0.1 && q[1].abs() < 1e-6 && q[2].abs() < 1e-6,
            "{q:?}"
        );
        // Yaw towards +x (the viewer's right: the subject's own left): the avatar turns to
        // its left, a negative turn about Unity's y.
        let turn = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.3);
        let q = head_of(&frame_packet(&[], &[], &turn));
        assert!(q[1] < -0.1 && q[0].abs() < 1e-6, "{q:?}");
        // Rolling towards the viewer's left (counter-clockwise seen by the viewer) tilts the
        // head to the subject's right: in the avatar's axes (+z its front) that is a
        // negative turn about z.
        let roll = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3);
        let q = head_of(&frame_packet(&[], &[], &roll));
        assert!(q[2] < -0.1, "{q:?}");
    }

    #[test]
    fn bare_addresses_get_the_default_port() {
        assert!(VmcSender::connect("127.0.0.1").is_ok());
        let v6 = VmcSender::connect("::1");
        assert!(
            v6.is_ok() || std::net::UdpSocket::bind("[::1]:0").is_err(),
            "{v6:?}"
        );
        assert!(VmcSender::connect("127.0.0.1:9").is_ok());
    }
}
