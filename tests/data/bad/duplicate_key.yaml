name: seed-abb-6r
convention: dh
length_unit: mm
angle_unit: deg
joints:
- {theta: 0.0, d: 335.0, a: 75.0, alpha: 90.0, min: -165.0, max: 165.0}
- {theta: 90.0, d: 0.0, a: 270.0, alpha: 0.0, min: -100.0, max: 100.0}
- {theta: 0.0, d: 0.0, a: 90.0, alpha: 90.0, min: -90.0, max: 70.0}
- {theta: 0.0, d: 295.0, a: 0.0, alpha: -90.0, min: -160.0, max: 160.0}
- {theta: 0.0, d: 0.0, a: 0.0, alpha: 90.0, min: -110.0, max: 110.0}
- {theta: 0.0, d: 80.0, a: 0.0, alpha: 0.0, min: -180.0, max: 180.0}
tool: {x: 30.0, x: 31.0, y: -20.0, z: 60.0, rx: 0.0, ry: 0.0, rz: 0.0}
base: {x: 0.0, y: 0.0, z: 0.0, rx: 0.0, ry: 0.0, rz: 0.0}
source: Calibration of Industrial Robot Kinematics Based on Results of Interpolating Error by Shape Function, Tables 1 (D-H
  link parameters) and 2 (nominal link lengths, mm); joint limits, theta offsets and tool as in robocal's FORMATS.md example.
