-- How each axis of the vehicle was commanded while a mission was recorded: under an autopilot,
-- by a pilot's stick, or in open loop (an identification trial). What a model can learn from the
-- commands depends on it: an autopilot's commands mirror the disturbances it cancels. The
-- simulator writes it; recordings and imports leave it empty (unknown).
CREATE TABLE axis_control (
  mission_id INTEGER NOT NULL REFERENCES missions (id) ON DELETE CASCADE,
  position   INTEGER NOT NULL,           -- order in which the axes were declared
  axis       TEXT NOT NULL,              -- "surge", "depth", "heading", ...
  mode       TEXT NOT NULL CHECK (mode IN ('autopilot', 'pilot', 'open_loop')),
  note       TEXT NOT NULL DEFAULT '',   -- exceptions ("closed loop outside 2-20 m: 0 s")
  PRIMARY KEY (mission_id, axis)
);
