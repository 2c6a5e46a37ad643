//! The nested belief model and the robot kinds: social, scripted and human (issues 3 and 6).
