//! Servo bus codecs and transports (Dynamixel 2.0, CubeMars AK MIT over CAN/SLCAN) and emulated servos.
