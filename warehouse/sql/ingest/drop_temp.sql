-- The batch's temporary tables.
drop table if exists checked_raw;
drop table if exists classified;
drop table if exists rec;
drop table if exists good_lines;
drop table if exists rejected_records;
drop table if exists record_lines;
drop table if exists csv_rejects;
drop table if exists csv_reject_scans;

