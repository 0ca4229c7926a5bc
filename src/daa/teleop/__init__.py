"""Human demonstrations with gaze: the browser teleoperation station (`daa teleop`).

`station` holds the episode being recorded and writes kept ones through the dataset's
crash-safe writer; `server` serves it to a page over a websocket; `inputs` and `gaze` turn
what the page sends into absolute arm targets and a stereo gaze.
"""
