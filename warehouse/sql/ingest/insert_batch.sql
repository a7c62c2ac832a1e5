-- One row in batches for the file being loaded; returns its batch_id.
insert into batches (source, profile, file, sha256, bytes, rows_read, rows_loaded, rows_rejected,
                     rows_duplicate, products_without_code, loaded_at, profile_sha256,
                     synthetic)
values ($source, $profile, $file, $sha256, $bytes, $rows_read, $rows_loaded, $rows_rejected,
        $rows_duplicate, 0, now()::timestamp, $profile_sha256, $synthetic)
returning batch_id
