"""The puck property tables as data (reference §2.5, §2.6; libbarrett property_list.cpp).

Each row is ``(id, name, width, access, unit, description)``. ``width`` is the firmware
variable's width in bits (16 → replies with DLC 4, 32 → DLC 6). ``access``: ``rw``, ``ro``
(the emulator ignores a SET) or ``wo`` (a command; a GET is not answered). Which variables
are read-only is our choice (reference §8 question 2); the ids, names and widths are facts.

32-bit motor properties occupy two ids; the second (the high word) is unnamed in libbarrett
and is *not* listed here, so a GET of it goes unanswered (reference §8 question 2: silence,
as for unknown ids, because a reply the host did not expect would sit in its per-id FIFO).

Version ranges follow libbarrett's ``getPropertyIdNoThrow``; only the ranges the reference
documents fully are tabulated (motor 132-174 in its sub-ranges and >= 175, safety >= 61,
F/T, monitor). This module is consumed by the codec, driver, emulator, REPL and DBC export.
"""

from __future__ import annotations

from typing import Final

Row = tuple[int, str, int, str, str, str]

#: ids 0..41, identical in motor, safety and F/T main firmware from VERS 61 on.
COMMON: Final[tuple[Row, ...]] = (
    (0, "VERS", 16, "ro", "", "firmware version"),
    (1, "ROLE", 16, "rw", "", "role (low 5 bits) and option bits (upper byte)"),
    (2, "SN", 16, "rw", "", "serial number"),
    (3, "ID", 16, "rw", "", "node id on the bus"),
    (4, "ERROR", 16, "rw", "", "error code (F/T: 0x7F while taring)"),
    (5, "STAT", 16, "rw", "", "status: 0 RESET (monitor), 2 READY; SET 2 wakes the puck"),
    (6, "ADDR", 16, "rw", "", "memory address for VALUE"),
    (7, "VALUE", 16, "rw", "", "memory value at ADDR"),
    (8, "MODE", 16, "rw", "", "motor 0 IDLE 1 DUTY 2 TORQUE 3 PID 4 VEL 5 TRAP; safety 0 ESTOP 1 IDLE 2 ON"),
    (9, "TEMP", 16, "ro", "degC", "board temperature"),
    (10, "PTEMP", 16, "ro", "degC", "peak temperature"),
    (11, "OTEMP", 16, "rw", "degC", "over-temperature limit"),
    (12, "BAUD", 16, "rw", "kbit/s", "CAN bit rate"),
    (13, "LOCK", 16, "rw", "", "configuration lock"),
    (14, "DIG0", 16, "rw", "", "digital I/O 0"),
    (15, "DIG1", 16, "rw", "", "digital I/O 1"),
    (16, "B", 16, "rw", "", "FET0 / brake output (synonym FET0)"),
    (17, "TENSION", 16, "rw", "", "FET1 / hand tensioner (synonym FET1)"),
    (18, "ANA0", 16, "ro", "", "analog input 0"),
    (19, "ANA1", 16, "ro", "", "analog input 1"),
    (20, "THERM", 16, "ro", "", "motor thermistor"),
    (21, "VBUS", 16, "ro", "V", "bus voltage"),
    (22, "IMOTOR", 16, "ro", "", "motor current"),
    (23, "VLOGIC", 16, "ro", "V", "logic supply voltage"),
    (24, "ILOGIC", 16, "ro", "", "logic supply current"),
    (25, "SG", 16, "ro", "", "strain gauge (fingertip torque)"),
    (26, "GRPA", 16, "rw", "", "group membership A"),
    (27, "GRPB", 16, "rw", "", "group membership B"),
    (28, "GRPC", 16, "rw", "", "group membership C"),
    (29, "CMD", 16, "wo", "", "command (hand: 13 HI, 18 CLOSE, 20 OPEN)"),
    (30, "SAVE", 16, "wo", "", "store property id to EEPROM (-1 = all)"),
    (31, "LOAD", 16, "wo", "", "reload property id from EEPROM"),
    (32, "DEF", 16, "wo", "", "reset property id to its default"),
    (33, "FIND", 16, "wo", "", "find index/home"),
    *((34 + i, f"X{i}", 16, "rw", "", f"scratch variable {i}") for i in range(8)),
)

#: Motor main firmware VERS >= 175, ids 42..108 (ids of 32-bit high words omitted).
MOTOR_175: Final[tuple[Row, ...]] = (
    (42, "T", 16, "rw", "puck torque unit", "torque command (synonym TORQ)"),
    (43, "MT", 16, "rw", "puck torque unit", "maximum torque; commands are clipped to +-MT"),
    (44, "V", 16, "rw", "count/ms", "velocity"),
    (45, "MV", 16, "rw", "count/ms", "maximum velocity"),
    (46, "MCV", 16, "rw", "count/ms", "maximum close velocity"),
    (47, "MOV", 16, "rw", "count/ms", "maximum open velocity"),
    (48, "P", 32, "rw", "count", "motor position; SET P redefines it (synonym AP)"),
    (50, "DP", 32, "rw", "count", "default position"),
    (52, "E", 32, "rw", "count", "trapezoidal move end point"),
    (54, "OT", 32, "rw", "count", "open target"),
    (56, "CT", 32, "rw", "count", "close target"),
    (58, "M", 32, "rw", "count", "move command"),
    (60, "DS", 16, "rw", "", "default step"),
    (61, "MOFST", 16, "rw", "", "mechanical offset"),
    (62, "IOFST", 16, "rw", "", "current sense offset"),
    (63, "UPSECS", 16, "ro", "s", "uptime"),
    (64, "OD", 16, "rw", "", "odometer"),
    (65, "MDS", 16, "rw", "", "maximum duty sum"),
    (66, "MECH", 32, "ro", "count", "absolute magnetic-encoder angle"),
    (68, "CTS", 32, "rw", "count/rev", "encoder counts per motor revolution"),
    (70, "PIDX", 16, "rw", "", "slot 1..4 of the packed torque frame this puck takes"),
    (71, "HSG", 16, "rw", "", "high strain gauge limit"),
    (72, "LSG", 16, "rw", "", "low strain gauge limit"),
    (73, "IVEL", 16, "rw", "", "initial velocity"),
    (74, "IOFF", 32, "rw", "count", "index offset"),
    (76, "MPE", 16, "rw", "count", "maximum position error"),
    (77, "HOLD", 16, "rw", "", "hold position after a move"),
    (78, "TSTOP", 16, "rw", "ms", "stop timeout"),
    (79, "KP", 16, "rw", "", "position loop P gain"),
    (80, "KD", 16, "rw", "", "position loop D gain"),
    (81, "KI", 16, "rw", "", "position loop I gain"),
    (82, "ACCEL", 16, "rw", "", "trapezoidal acceleration"),
    (83, "TENST", 16, "rw", "", "tensioner setting"),
    (84, "TENSO", 16, "rw", "", "tensioner offset"),
    (85, "JIDX", 16, "rw", "", "joint index"),
    (86, "IPNM", 16, "rw", "puck torque unit/(N*m)", "puck torque units per N*m of motor torque"),
    (87, "HALLS", 16, "ro", "", "Hall sensor state"),
    (88, "HALLH", 32, "ro", "", "Hall history"),
    (90, "POLES", 16, "rw", "", "motor pole count (12 base, 8 J5-J6 / gimbals, 6 wrist J7)"),
    (91, "IKP", 16, "rw", "", "current loop P gain"),
    (92, "IKI", 16, "rw", "", "current loop I gain"),
    (93, "IKCOR", 16, "rw", "", "current loop correction"),
    (94, "EN", 32, "rw", "", "enable"),
    (96, "JP", 32, "rw", "count", "joint (secondary) encoder position; packed reply on group 7"),
    (98, "JOFST", 32, "rw", "count", "joint encoder offset"),
    (100, "TIE", 16, "rw", "", "tie (hand)"),
    (101, "ECMAX", 16, "ro", "", "joint-encoder index: max (non-zero = index found)"),
    (102, "ECMIN", 16, "ro", "", "joint-encoder index: min (non-zero = index found)"),
    (103, "LFLAGS", 16, "rw", "", "loop flags"),
    (104, "LCTC", 16, "rw", "", "loop control torque coefficient"),
    (105, "LCVC", 16, "rw", "", "loop control velocity coefficient"),
    (106, "TACT", 16, "rw", "", "tactile mode: 0 none 1 TOP10 2 FULL 3 TARE"),
    (107, "TACTID", 16, "ro", "", "tactile id (-2 = init error)"),
    (108, "IHIT", 16, "rw", "", "current at hit"),
)

#: VERS 168-174: id 108 is ITOR instead of IHIT.
ITOR: Final[Row] = (108, "ITOR", 16, "rw", "", "torque current")

#: Safety puck main firmware VERS >= 61, ids 42..56. PEN is 32-bit: libbarrett reads bits up
#: to 27 (reference §2.3); the others' widths are unknown (§8 question 3) and taken as 16.
SAFETY_61: Final[tuple[Row, ...]] = (
    (42, "ZERO", 16, "rw", "", "1 once the host has defined the arm position; velocity checks need it"),
    (43, "PEN", 32, "ro", "", "pendant state: fault levels, display, lights, button"),
    (44, "SAFE", 16, "rw", "", "meaning unknown (btutil writes 4, 5, 0)"),
    (45, "VL1", 16, "rw", "Q4.12 m/s", "velocity warning limit at the elbow point"),
    (46, "VL2", 16, "rw", "Q4.12 m/s", "velocity fault limit at the elbow point (0 = never)"),
    (47, "TL1", 16, "rw", "puck torque unit", "torque warning limit"),
    (48, "TL2", 16, "rw", "puck torque unit", "torque fault limit"),
    (49, "VOLTL1", 16, "rw", "V", "low bus voltage warning"),
    (50, "VOLTL2", 16, "rw", "V", "low bus voltage fault"),
    (51, "VOLTH1", 16, "rw", "V", "high bus voltage warning"),
    (52, "VOLTH2", 16, "rw", "V", "high bus voltage fault"),
    (53, "PWR", 16, "ro", "", "power"),
    (54, "MAXPWR", 16, "rw", "", "maximum power"),
    (55, "IFAULT", 16, "rw", "sample", "velocity-fault samples to ignore (after P is redefined)"),
    (56, "VNOM", 16, "rw", "V", "nominal bus voltage"),
)

#: Force/torque sensor firmware (one table, looked up with VERS 0), ids 42..64.
FORCE_TORQUE: Final[tuple[Row, ...]] = (
    *((42 + i, f"SG{i + 1}", 16, "ro", "", f"strain gauge {i + 1}") for i in range(6)),
    (48, "FX", 16, "ro", "N/256", "force x"),
    (49, "FY", 16, "ro", "N/256", "force y"),
    (50, "FZ", 16, "ro", "N/256", "force z"),
    (51, "TX", 16, "ro", "N*m/4096", "torque x"),
    (52, "TY", 16, "ro", "N*m/4096", "torque y"),
    (53, "TZ", 16, "ro", "N*m/4096", "torque z"),
    (54, "FT", 16, "rw", "", "GET: force + torque frames on groups 10/11; SET 0: tare"),
    (55, "AX", 16, "ro", "g/1024", "acceleration x"),
    (56, "AY", 16, "ro", "g/1024", "acceleration y"),
    (57, "AZ", 16, "ro", "g/1024", "acceleration z"),
    (58, "GM", 16, "rw", "", "gauge matrix"),
    (59, "OV", 16, "ro", "", "overload"),
    (60, "LED", 16, "rw", "", "LED"),
    (61, "T1", 16, "ro", "", "temperature 1"),
    (62, "T2", 16, "ro", "", "temperature 2"),
    (63, "T3", 16, "ro", "", "temperature 3"),
    (64, "A", 16, "ro", "", "GET: accelerometer frame on group 12"),
)

#: Monitor firmware (STAT = 0), ids 0..10.
MONITOR: Final[tuple[Row, ...]] = (
    *COMMON[:8],
    (8, "LOCK", 16, "rw", "", "configuration lock"),
    (9, "SAVE", 16, "wo", "", "store property id to EEPROM"),
    (10, "LOAD", 16, "wo", "", "reload property id from EEPROM"),
)

#: Synonyms accepted by name lookup (libbarrett property_list.py ``PROP_SYNONYMS``).
SYNONYMS: Final[dict[str, str]] = {"AP": "P", "TORQ": "T", "FET0": "B", "FET1": "TENSION"}
