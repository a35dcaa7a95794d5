#!/usr/bin/env bash
# The bad inputs of docs/RELIABILITY.md's table, tried against a database holding one imported
# mission: prints, tab-separated, each input, the exit code, what the user sees (the error line)
# and whether the stored data is unchanged (a digest of the missions rows and stored chunks).
# Needs a build (scripts/setup.sh) and the sqlite3 shell; works in a temporary folder it names.
set -u
A="${A:-$(cd "$(dirname "$0")/.." && pwd)/build/cli/anemone}"
S="$(cd "$(dirname "$0")/.." && pwd)/sample_missions"
W=$(mktemp -d)
cd "$W"
db=$W/a.db
$A --db $db import --mission good --mapping $S/mappings/sample_rov.toml --dir $S/transit >/dev/null 2>&1
digest() { sqlite3 "$db" "SELECT count(*) FROM missions; SELECT name, state FROM missions; SELECT count(*), sum(length(data)) FROM chunks;" 2>/dev/null | sha256sum | cut -c1-12; }
before=$(digest)
try() {
  local what=$1; shift
  local err rc
  err=$("$@" 2>&1 >/dev/null); rc=$?; if grep -q "anemone: error" <<<"$err"; then err=$(grep "anemone: error" <<<"$err" | tail -1); fi
  local after; after=$(digest)
  printf '%s\t%s\t%s\t%s\n' "$what" "$rc" "$(echo "$err" | grep -v '^listening' | head -1 | cut -c1-220)" "$([[ $after == "$before" ]] && echo unchanged || echo CHANGED)"
}
mkdir bad1 && cp $S/transit/*.csv bad1/ && sed -i '5s/.*/4,1669909208080,1669909208099000,0,2.x,0.01/' bad1/control.csv
try "CSV row with a non-number" $A --db $db import --mission b1 --mapping $S/mappings/sample_rov.toml --dir bad1
mkdir bad2 && cp $S/transit/*.csv bad2/ && head -c 3000 $S/transit/control.csv > bad2/control.csv
try "CSV cut mid-line" $A --db $db import --mission b2 --mapping $S/mappings/sample_rov.toml --dir bad2
mkdir bad3 && cp $S/transit/*.csv bad3/ && printf '\x00\x01\xff\xfe' >> bad3/state.csv
try "binary bytes appended to a CSV" $A --db $db import --mission b3 --mapping $S/mappings/sample_rov.toml --dir bad3
sed 's/^role = "control"/rol = "control"/' $S/mappings/sample_rov.toml > map_bad.toml
try "mapping with a misspelt key" $A --db $db import --mission b4 --mapping map_bad.toml --dir $S/transit
printf '[mission\nvehicle = 1\n' > map_syntax.toml
try "mapping with a TOML syntax error" $A --db $db import --mission b5 --mapping map_syntax.toml --dir $S/transit
try "import into an existing mission name" $A --db $db import --mission good --mapping $S/mappings/sample_rov.toml --dir $S/transit
printf 'name = "v"\n[[stream]]\nname = 3\n' > veh_bad.toml
try "vehicle config with a wrong type" $A --db $db record --mission b6 --config veh_bad.toml --udp 127.0.0.1:0
sed 's/^epochs = 3000/epoch = 3000/' $S/sweeps/small.toml > sweep_bad.toml
try "sweep spec with an unknown key" $A --db $db sweep plan sweep_bad.toml
printf 'not a model\n' > m.model
try "a text file as model" $A model show m.model
$A --db $db train --mission good --rate 10 --hidden 4 --epochs 2 --window 200 --patience 0 --out good.model >/dev/null 2>&1
head -c $(( $(stat -c %s good.model) / 2 )) good.model > half.model
try "a model file cut in half" $A model show half.model
cp good.model flip.model
at=$(($(stat -c %s good.model) / 2))
byte=$(od -An -tu1 -j "$at" -N1 good.model | tr -d ' ')
printf "$(printf '\\%03o' $((byte ^ 64)))" | dd of=flip.model bs=1 seek="$at" conv=notrunc 2>/dev/null
try "a model file with one flipped byte" $A --db $db eval --model flip.model --mission good --horizon 5
printf 'hello, not sqlite, padding padding padding padding padding padding padding padding\n%.0s' {1..50} > notdb.db
try "a text file as --db" $A --db notdb.db missions
cp $db newer.db && sqlite3 newer.db "PRAGMA user_version = 999"
try "a database from a newer anemone" $A --db newer.db missions
head -c $(( $(stat -c %s $db) / 2 )) $db > halfdb.db
try "a database file cut in half" $A --db halfdb.db check
try "sync at rate 0" $A --db $db sync --mission good --rate 0
try "sync at 1e9 Hz" $A --db $db sync --mission good --rate 1e9
try "sync at 1e18 Hz" $A --db $db sync --mission good --rate 1e18
try "sync with an offset of 1e10 s" $A --db $db sync --mission good --rate 10 --offset state=1e10
sed 's/^receive_time = .*/row_time = { period_s = 0.05, start_s = -1e300 }/' $S/mappings/sample_rov.toml > map_far.toml
try "mapping with start_s = -1e300" $A --db $db import --mission b7 --mapping map_far.toml --dir $S/transit
$A --db other.db init >/dev/null 2>&1
try "backup onto an existing database" $A --db other.db backup --out $db
try "resume with other options" $A --db $db train --mission good --rate 10 --hidden 4 --epochs 3 --window 200 --patience 0 --P 3 --out good.model --resume
try "eval with a warm-up longer than the data" $A --db $db eval --model good.model --mission good --warmup 100000
try "an output among the inputs" $A --db $db train --mission good --rate 10 --inputs tau_N,depth --outputs depth --out x.model
try "an unknown channel" $A --db $db train --mission good --rate 10 --inputs tau_q --out x.model
try "--inputs with an unterminated quote" $A --db $db train --mission good --rate 10 --inputs '"tau_x' --out x.model
try "report into a path that is a file" $A --db $db report --model good.model --mission good --out good.model/sub
try "export to a missing folder" $A --db $db export --mission good --format csv --out nodir/x.csv
try "export onto the database itself" $A --db $db export --mission good --format csv --out $db
try "train --out onto another database" $A --db $db train --mission good --rate 10 --hidden 4 --epochs 1 --out other.db
try "a mission named twice" $A --db $db train --mission good --mission good --rate 10 --out x.model
try "--P 3000" $A --db $db train --mission good --rate 10 --P 3000 --out x.model
: > empty.db
try "an empty file as --db" $A --db empty.db missions
try "datasets delete with an empty hash" $A --db $db datasets delete "" --mission good --yes
N="x'); DROP TABLE missions;--"
try "mission named like SQL injection" $A --db $db simulate --plan transit --mission "$N" --duration 5
sqlite3 $db "SELECT name FROM missions" | grep -c "DROP TABLE" | sed 's/^/  stored verbatim rows: /'
before=$(digest)
try "mission rename to an existing name" $A --db $db missions rename good "$N"
try "export --out - to a full device" sh -c "'$A' --db '$db' export --mission good --out - >/dev/full"
try "export under a 64 KiB file size limit" sh -c "ulimit -f 128; '$A' --db '$db' export --raw --mission good --out big.csv"
try "--weight-decay -1" $A --db $db train --mission good --rate 10 --weight-decay -1 --out x.model
echo "work dir: $W"
