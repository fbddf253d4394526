# glove -> hand retargeting: q = clip(A @ theta + b, limits), theta in radians
layout: 22
joints:
  thumb_rot: {ThumbRotate: 1.0, ThumbAb: 1.0}
  thumb_mcp: {ThumbMPJ: 1.0}
  index_mcp: {IndexMPJ: 1.0}
  index_pip: {IndexPIJ: 1.0, IndexDIJ: 0.5}
  middle_mcp: {MiddleMPJ: 1.0}
  middle_pip: {MiddlePIJ: 1.0, MiddleDIJ: 0.5}
  ring_mcp: {RingMPJ: 1.0}
  ring_pip: {RingPIJ: 1.0, RingDIJ: 0.5}
  pinky_mcp: {PinkieMPJ: 1.0}
  pinky_pip: {PinkiePIJ: 1.0, PinkieDIJ: 0.5}
offset: {}
lowpass_hz: null
