//! Per-robot lists kept in chunks of robots, one buffer a chunk: a phase
//! that goes through the robots in order reads memory in order, and a
//! chunk is filled by one thread, in robot order.

/// Robots a chunk of [`Chunked`] lists.
pub(super) const CHUNK: usize = 64;

/// A list per robot, kept in chunks of [`CHUNK`] robots.
#[derive(Clone)]
pub(super) struct Chunked<T> {
    pub(super) robots: usize,
    pub(super) chunks: Vec<Chunk<T>>,
}

#[derive(Clone)]
pub(super) struct Chunk<T> {
    pub(super) items: Vec<T>,
    /// Where each of the chunk's robots' lists ends in `items`.
    ends: Vec<u32>,
}

impl<T> Default for Chunked<T> {
    fn default() -> Self {
        Chunked {
            robots: 0,
            chunks: Vec::new(),
        }
    }
}

impl<T> Chunked<T> {
    /// Room for `robots` lists (their contents are the filler's).
    pub(super) fn resize(&mut self, robots: usize) {
        self.robots = robots;
        self.chunks.resize_with(robots.div_ceil(CHUNK), || Chunk {
            items: Vec::new(),
            ends: Vec::new(),
        });
    }

    /// Robot `i`'s list.
    pub(super) fn get(&self, i: usize) -> &[T] {
        let c = &self.chunks[i / CHUNK];
        let j = i % CHUNK;
        let start = if j == 0 { 0 } else { c.ends[j - 1] as usize };
        &c.items[start..c.ends[j] as usize]
    }
}

impl<T> Chunk<T> {
    pub(super) fn clear(&mut self) {
        self.items.clear();
        self.ends.clear();
    }

    /// Ends the list of the chunk's next robot at what `items` holds now.
    pub(super) fn close(&mut self) {
        self.ends.push(self.items.len() as u32);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_robot_reads_back_its_own_list_across_chunks() {
        let mut c = Chunked::<u32>::default();
        let n = 2 * CHUNK + 5;
        c.resize(n);
        for (k, chunk) in c.chunks.iter_mut().enumerate() {
            chunk.clear();
            for j in 0..CHUNK.min(n - k * CHUNK) {
                let i = (k * CHUNK + j) as u32;
                // Robot i's list: i copies of i, at most 3.
                chunk.items.extend(std::iter::repeat_n(i, (i % 4) as usize));
                chunk.close();
            }
        }
        for i in 0..n {
            let list = c.get(i);
            assert_eq!(list.len(), i % 4, "robot {i}");
            assert!(list.iter().all(|&x| x as usize == i));
        }
    }
}
