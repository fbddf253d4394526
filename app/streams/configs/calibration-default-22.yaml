# CyberGlove calibration: angle_rad = gain * reading + offset (reading 0..1)
layout: 22
sensors:
  ThumbRotate: {gain: 2.5, offset: -0.5}
  ThumbMPJ: {gain: 2.5, offset: -0.5}
  ThumbIJ: {gain: 2.5, offset: -0.5}
  ThumbAb: {gain: 1.2, offset: -0.6}
  IndexMPJ: {gain: 2.5, offset: -0.5}
  IndexPIJ: {gain: 2.5, offset: -0.5}
  IndexDIJ: {gain: 2.5, offset: -0.5}
  MiddleMPJ: {gain: 2.5, offset: -0.5}
  MiddlePIJ: {gain: 2.5, offset: -0.5}
  MiddleDIJ: {gain: 2.5, offset: -0.5}
  MiddleIndexAb: {gain: 1.2, offset: -0.6}
  RingMPJ: {gain: 2.5, offset: -0.5}
  RingPIJ: {gain: 2.5, offset: -0.5}
  RingDIJ: {gain: 2.5, offset: -0.5}
  RingMiddleAb: {gain: 1.2, offset: -0.6}
  PinkieMPJ: {gain: 2.5, offset: -0.5}
  PinkiePIJ: {gain: 2.5, offset: -0.5}
  PinkieDIJ: {gain: 2.5, offset: -0.5}
  PinkieRingAb: {gain: 1.2, offset: -0.6}
  PalmArch: {gain: 1.2, offset: -0.6}
  WristPitch: {gain: 1.2, offset: -0.6}
  WristYaw: {gain: 1.2, offset: -0.6}
