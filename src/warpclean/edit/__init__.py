"""Clip edits: artifacts put in on purpose (`corrupt`), several clips in one (`compose`), a looping clip tiled
(`loop`), characters moved apart where they overlap (`separate`), a kicked ball added (`kicked_ball`, `strike_sim`),
and the reference passes a cleanup may run before training (`smoothing`, `stance_hold`)."""
