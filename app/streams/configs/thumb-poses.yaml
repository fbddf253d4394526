# Thumb poses for `fdms calibrate --thumb-poses`: the least-squares fit of the two
# thumb rows of the retargeting map (thumb_rot, thumb_mcp) over 5-8 poses. Each pose
# gives hand-joint targets the user copies; joints left out stay flat. Spread the
# poses over the thumb's range: the fit is only as good as their variety.
units: deg
poses:
  beside_index:   {thumb_rot: 0,  thumb_mcp: 0}
  bent_in_plane:  {thumb_rot: 0,  thumb_mcp: 45}
  half_opposed:   {thumb_rot: 45, thumb_mcp: 10}
  half_bent:      {thumb_rot: 45, thumb_mcp: 45}
  opposed:        {thumb_rot: 80, thumb_mcp: 15}
  opposed_pinch:  {thumb_rot: 80, thumb_mcp: 50}
