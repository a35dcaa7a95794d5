-- Retraining (`anemone retrain`): a sweep that retrains the best configurations of an earlier
-- sweep on new missions, warm-started from its models, names that sweep as its parent. No
-- foreign key: a merged database may hold a child without its parent, and deleting a parent
-- leaves its children (whose results stand on their own) in place.
ALTER TABLE sweeps ADD COLUMN parent TEXT;
