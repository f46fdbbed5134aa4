"""An AmigoBot emulator that speaks the robot's own wire protocol over TCP."""
