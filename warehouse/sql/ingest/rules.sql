-- rules: the profile's accident-type rules (filled from Python). Grain: one row per rule.
create or replace temp table rules (
    rule_no       integer,
    accident_type varchar,
    rule          varchar
)
