"""The Barrett WAM puck CAN protocol: one pure codec for host and device side (STYLE 1).

Reference: ``shared/reference/puck-protocol.md``. Submodules:

* :mod:`.ids` -- 11-bit identifiers, node ids, groups;
* :mod:`.properties` / :mod:`.property_data` -- the property tables as data, per firmware;
* :mod:`.states` -- STAT, ROLE, motor and safety MODE values;
* :mod:`.messages` -- GET / SET / reply;
* :mod:`.packed` -- 22-bit positions, 14-bit torques;
* :mod:`.sensors` -- F/T and tactile frames; :mod:`.pendant` -- the safety puck's PEN;
* :mod:`.decode` -- classify and describe any frame.

Builders return :class:`~wamcell.protocols.frame.CanFrame` values (STYLE 6); parsers raise
:class:`~wamcell.errors.ProtocolError` and nothing else on malformed input.
"""

from wamcell.protocols.puck.decode import HostRequest, Message, decode, describe, parse_host_frame
from wamcell.protocols.puck.ids import (
    HAND_PUCKS,
    HOST,
    SAFETY_BROADCAST_ID,
    WAM_PUCKS,
    Address,
    Group,
    Node,
    bus_id,
    from_puck,
    parse_target,
    split_id,
    to_group,
    to_node,
)
from wamcell.protocols.puck.messages import (
    GetRequest,
    PropertyReply,
    SetRequest,
    make_get,
    make_reply,
    make_set,
    parse_get,
    parse_reply,
    parse_set,
    wrap,
)
from wamcell.protocols.puck.packed import (
    POSITION_MAX,
    POSITION_MIN,
    TORQUE_LIMIT,
    PositionReply,
    TorqueCommand,
    make_position_reply,
    make_torques,
    make_wam_torques,
    pack_position,
    pack_torques,
    parse_position,
    parse_torques,
    position_of,
    torque_slot,
    unpack_torques,
    wrap22,
)
from wamcell.protocols.puck.pendant import Button, Level, PendantState, decode_pen, encode_pen
from wamcell.protocols.puck.properties import (
    Access,
    Kind,
    Property,
    PropertyTable,
    effective_kind,
    property_table,
    role_kind,
)
from wamcell.protocols.puck.sensors import (
    FtChannel,
    FtFrame,
    TactileFrame,
    ft_raw,
    make_ft_frame,
    make_tactile_full,
    parse_ft,
    parse_tactile_full,
)
from wamcell.protocols.puck.states import MotorMode, Role, RoleOption, SafetyMode, Stat

__all__ = [
    "HAND_PUCKS", "HOST", "POSITION_MAX", "POSITION_MIN", "SAFETY_BROADCAST_ID", "TORQUE_LIMIT",
    "WAM_PUCKS", "Access", "Address", "Button", "FtChannel", "FtFrame", "GetRequest", "Group",
    "HostRequest", "Kind", "Level", "Message", "MotorMode", "Node", "PendantState", "PositionReply",
    "Property", "PropertyReply", "PropertyTable", "Role", "RoleOption", "SafetyMode", "SetRequest",
    "Stat", "TactileFrame", "TorqueCommand", "bus_id", "decode", "decode_pen", "describe",
    "effective_kind", "encode_pen", "from_puck", "ft_raw", "make_ft_frame", "make_get",
    "make_position_reply", "make_reply", "make_set", "make_tactile_full", "make_torques",
    "make_wam_torques", "pack_position", "pack_torques", "parse_ft", "parse_get", "parse_host_frame",
    "parse_position", "parse_reply", "parse_set", "parse_tactile_full", "parse_target",
    "parse_torques", "position_of", "property_table", "role_kind", "split_id", "to_group", "to_node",
    "torque_slot", "unpack_torques", "wrap", "wrap22",
]
