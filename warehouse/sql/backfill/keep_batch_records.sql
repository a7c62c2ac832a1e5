-- Backfill: keep in classified only the records that batch $batch_id loaded (the same report id at
-- the same physical line), so that the fields read next are exactly those of the batch's reports.
-- Grain of classified afterwards: one row per loaded report of the batch.
delete from classified as c
where c.status <> 'new'
   or not exists (
        select 1 from reports as r
        where r.batch_id = $batch_id and r.source = $source
          and r.report_id = c.report_id and r.line_no = c.line_no)
