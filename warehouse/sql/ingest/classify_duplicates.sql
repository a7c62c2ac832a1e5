-- Marks the duplicates in classified: a valid record whose report id occurs earlier in this file,
-- or is already in the warehouse for $source (rec = a record's rowid in classified, its file order). The first occurrence in the file stays new.
-- Ids are first grouped by their 64-bit hash (a cheap integer aggregate); only the ids whose hash
-- occurs more than once are compared exactly. Grain of dup: one row per duplicate record.
update classified
set status = 'duplicate'
from (
    with

    repeated_hashes as (   -- grain: one row per id hash shared by several valid records (a superset of repeated ids)
        select hash(report_id) as h
        from classified
        where status = 'new'
        group by hash(report_id)
        having count(*) > 1
    ),

    candidates as (        -- grain: one row per valid record whose id hash repeats
        select c.rowid as rec, c.report_id
        from classified as c
        semi join repeated_hashes as r on r.h = hash(c.report_id)
        where c.status = 'new'
    ),

    later as (             -- grain: one row per valid record whose id occurred earlier in the file
        select rec
        from candidates
        qualify rec > min(rec) over (partition by report_id)
    ),

    known as (             -- grain: one row per valid record whose id is already loaded for this source
        select c.rowid as rec
        from classified as c
        semi join reports as k on k.source = $source and k.report_id = c.report_id
        where c.status = 'new'
    )

    select rec from later
    union
    select rec from known
) as dup
where classified.rowid = dup.rec
